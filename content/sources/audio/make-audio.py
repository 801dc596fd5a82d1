#!/usr/bin/env python3
"""Regenerates the demo clips' audio: a clapper strike (the opera's ban
rhythm, synthesised with sox) then the clip's first Chinese caption spoken by
espeak-ng, fitted to the clip's length. Needs sox and espeak-ng (Debian
packages). The committed WAV files are its output; the build only reads them.

    python3 content/sources/audio/make-audio.py
"""
import pathlib
import subprocess
import tempfile
import tomllib

HERE = pathlib.Path(__file__).resolve().parent
CHARACTERS = HERE.parent / "characters"

for clip in sorted(CHARACTERS.glob("*/clips/*.toml")):
    src = tomllib.loads(clip.read_text())
    if "take" in src or "speech" in src:
        # A performance-capture take: content/sources/takes/make-take.py; a
        # speech clip's audio is spoken at build time, or its recording was
        # made by `cargo run -p lianpu-content --example speech_bench --
        # --write-recording`.
        continue
    audio = (clip.parent / src["audio"]).resolve()
    seconds = sum(a["time"] for a in src["action"])
    line = next((a["caption"]["zh"] for a in src["action"] if "caption" in a), "")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        speech = tmp / "speech.wav"
        # Speak a little faster for short clips so the words fit.
        speed = 175 if seconds >= 3 else 220
        # cmn-latn-pinyin: Debian's plain cmn voice reads each character's
        # pinyin as English ("ti three" for 铁).
        subprocess.run(["espeak-ng", "-v", "cmn-latn-pinyin", "-s", str(speed), "-w", str(speech), line],
                       check=True)
        clap = tmp / "clap.wav"
        subprocess.run(["sox", "-n", "-r", "16000", "-c", "1", "-b", "16", str(clap),
                        "synth", "0.12", "pinknoise", "fade", "0", "0.12", "0.1", "gain", "-6"], check=True)
        body = tmp / "body.wav"
        subprocess.run(["sox", str(speech), "-r", "16000", "-c", "1", "-b", "16", str(body), "gain", "-n", "-3"], check=True)
        subprocess.run(["sox", str(clap), str(body), str(audio), "pad", "0", "20", "trim", "0", str(seconds),
                        "fade", "0", str(seconds), "0.05"], check=True)
    print(f"{audio.relative_to(HERE.parent.parent.parent)}: {seconds:.2f} s")
