# Speaks one line with espeak-ng and prints what it said, for the compiler's
# speech clips (content/compiler/src/speech/espeak.rs runs it, one process a
# line: espeak-ng keeps state between utterances in a process, and a build
# must be byte-identical).
#
#   python3 speak.py VOICE RATE PITCH < line.txt
#
# Prints one JSON object: sample_rate, samples (16-bit little-endian mono,
# base64), marks ([sample, "phoneme", mnemonic] and [sample, "word", first
# character from 0, characters]), version. Exit 3: espeak-ng is missing;
# exit 4: no such voice.
import base64
import ctypes
import json
import os
import sys


class EventId(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p), ("string", ctypes.c_char * 8)]


class Event(ctypes.Structure):  # espeak_EVENT of speak_lib.h
    _fields_ = [
        ("type", ctypes.c_int),
        ("unique_identifier", ctypes.c_uint),
        ("text_position", ctypes.c_int),
        ("length", ctypes.c_int),
        ("audio_position", ctypes.c_int),
        ("sample", ctypes.c_int),
        ("user_data", ctypes.c_void_p),
        ("id", EventId),
    ]


class Voice(ctypes.Structure):  # espeak_VOICE of speak_lib.h
    _fields_ = [
        ("name", ctypes.c_char_p),
        ("languages", ctypes.c_void_p),
        ("identifier", ctypes.c_char_p),
        ("gender", ctypes.c_ubyte),
        ("age", ctypes.c_ubyte),
        ("variant", ctypes.c_ubyte),
        ("xx1", ctypes.c_ubyte),
        ("score", ctypes.c_int),
        ("spare", ctypes.c_void_p),
    ]


AUDIO_OUTPUT_SYNCHRONOUS = 2
INITIALIZE_PHONEME_EVENTS = 0x0001
INITIALIZE_DONT_EXIT = 0x8000  # without it espeak-ng exits when its data is missing
POS_CHARACTER = 1
CHARS_UTF8 = 1
RATE, PITCH = 1, 3
EVENT_WORD, EVENT_PHONEME = 1, 7


def languages(pointer):
    # (priority byte, NUL-terminated name) pairs, ended by a zero byte.
    out, at = [], pointer
    while at and ctypes.c_ubyte.from_address(at).value != 0:
        name = ctypes.string_at(at + 1)
        out.append(name.decode("utf-8", "replace"))
        at += 2 + len(name)
    return out


def has_voice(lib, voice):
    base, _, variant = voice.partition("+")
    lib.espeak_ListVoices.restype = ctypes.POINTER(ctypes.POINTER(Voice))
    voices = lib.espeak_ListVoices(None)
    found = False
    i = 0
    while voices[i]:
        v = voices[i].contents
        ident = (v.identifier or b"").decode("utf-8", "replace").rsplit("/", 1)[-1]
        if ident.lower() == base.lower() or base.lower() in (l.lower() for l in languages(v.languages)):
            found = True
        i += 1
    if found and variant:
        path = ctypes.c_char_p()
        lib.espeak_Info(ctypes.byref(path))
        found = os.path.isfile(os.path.join((path.value or b"").decode(), "voices", "!v", variant))
    return found


def main():
    voice, rate, pitch = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    text = sys.stdin.buffer.read()
    try:
        lib = ctypes.CDLL("libespeak-ng.so.1")
    except OSError as e:
        print(f"espeak-ng is not installed ({e})", file=sys.stderr)
        return 3
    sample_rate = lib.espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, None, INITIALIZE_PHONEME_EVENTS | INITIALIZE_DONT_EXIT)
    if sample_rate <= 0:
        print(f"espeak-ng did not start: its voice data is missing or unreadable ({sample_rate})", file=sys.stderr)
        return 3
    if not has_voice(lib, voice):
        print(f"espeak-ng has no voice {voice!r}", file=sys.stderr)
        return 4
    samples, marks = [], []

    @ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.POINTER(Event))
    def collect(wav, count, events):
        if wav and count > 0:
            samples.append(ctypes.string_at(wav, count * 2))
        i = 0
        while events[i].type != 0:
            e = events[i]
            if e.type == EVENT_PHONEME:
                marks.append([e.sample, "phoneme", e.id.string.decode("ascii", "replace")])
            elif e.type == EVENT_WORD:
                # espeak-ng counts characters from 1.
                marks.append([e.sample, "word", max(e.text_position, 1) - 1, max(e.length, 0)])
            i += 1
        return 0

    lib.espeak_SetSynthCallback(collect)
    lib.espeak_SetVoiceByName(voice.encode())
    lib.espeak_SetParameter(RATE, rate, 0)
    lib.espeak_SetParameter(PITCH, pitch, 0)
    line = text + b"\0"
    rc = lib.espeak_Synth(line, len(line), 0, POS_CHARACTER, 0, CHARS_UTF8, None, None)
    if rc != 0:
        print(f"espeak-ng could not speak the text (error {rc})", file=sys.stderr)
        return 5
    lib.espeak_Info.restype = ctypes.c_char_p
    version = (lib.espeak_Info(None) or b"unknown").decode()
    pcm = b"".join(samples)
    if sys.byteorder != "little":
        a = bytearray(pcm)
        a[0::2], a[1::2] = a[1::2], a[0::2]
        pcm = bytes(a)
    json.dump({"sample_rate": sample_rate, "samples": base64.b64encode(pcm).decode(), "marks": marks, "version": version}, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
