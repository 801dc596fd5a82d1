//! espeak-ng, asked to speak a line. Each line is spoken by a process of
//! its own (`speak.py`, which loads `libespeak-ng.so.1` through Python's
//! ctypes): within one process espeak-ng's output depends on what it said
//! before (the same line spoken twice came out a few samples apart), a
//! build must be byte-identical, and the library cannot be unloaded and
//! loaded again safely (PulseAudio, D-Bus and X11 come with it and leave
//! thread-exit handlers behind: tried, it crashed). Only speech clips need
//! espeak-ng and python3; the compiler builds everything else without
//! them.

use std::io::Write;
use std::process::{Command, Stdio};

use base64::Engine;

/// What espeak-ng said a stretch of its output was.
#[derive(Clone, Debug, PartialEq)]
pub enum Mark {
    /// A phoneme (espeak-ng's mnemonic, as `espeak-ng -x` writes them)
    /// starting at this sample.
    Phoneme(String),
    /// A word starting at this sample: its first character's index in the
    /// text (characters, from 0) and its length in characters.
    Word { char_index: usize, chars: usize },
}

#[derive(Clone, Debug)]
pub struct Spoken {
    pub sample_rate: u32,
    pub samples: Vec<i16>,
    /// Marks in order, each at the output sample where it starts.
    pub marks: Vec<(usize, Mark)>,
    /// espeak-ng's version.
    pub version: String,
}

#[derive(Debug, thiserror::Error)]
pub enum EspeakError {
    #[error("{0}; speech clips need it: on Debian, apt-get install espeak-ng")]
    Missing(String),
    #[error(
        "python3 could not be run ({0}); speech clips need it to drive espeak-ng: on Debian, apt-get install python3"
    )]
    NoPython(String),
    #[error("{0} (espeak-ng --voices lists them)")]
    UnknownVoice(String),
    #[error("espeak-ng could not speak the line: {0}")]
    Synth(String),
}

const SPEAK_PY: &str = include_str!("speak.py");

#[derive(serde::Deserialize)]
struct Said {
    sample_rate: u32,
    samples: String,
    marks: Vec<serde_json::Value>,
    version: String,
}

/// Speaks `text` (UTF-8) in `voice` (an espeak-ng voice or language, with
/// an optional `+variant`) at `rate` words a minute and `pitch` (0-99):
/// the samples and where each phoneme and word starts.
pub fn speak(text: &str, voice: &str, rate: u32, pitch: u32) -> Result<Spoken, EspeakError> {
    let mut child = Command::new("python3")
        .arg("-c")
        .arg(SPEAK_PY)
        .arg(voice)
        .arg(rate.to_string())
        .arg(pitch.to_string())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| EspeakError::NoPython(e.to_string()))?;
    child
        .stdin
        .take()
        .expect("piped")
        .write_all(text.as_bytes())
        .map_err(|e| EspeakError::Synth(e.to_string()))?;
    let out = child
        .wait_with_output()
        .map_err(|e| EspeakError::Synth(e.to_string()))?;
    let said = String::from_utf8_lossy(&out.stderr).trim().to_owned();
    match out.status.code() {
        Some(0) => {}
        Some(3) => return Err(EspeakError::Missing(said)),
        Some(4) => return Err(EspeakError::UnknownVoice(said)),
        _ => return Err(EspeakError::Synth(said)),
    }
    let s: Said =
        serde_json::from_slice(&out.stdout).map_err(|e| EspeakError::Synth(e.to_string()))?;
    let pcm = base64::engine::general_purpose::STANDARD
        .decode(s.samples)
        .map_err(|e| EspeakError::Synth(e.to_string()))?;
    let samples = pcm
        .chunks_exact(2)
        .map(|b| i16::from_le_bytes([b[0], b[1]]))
        .collect();
    let bad = || EspeakError::Synth("speak.py printed a mark it should not have".into());
    let marks = s
        .marks
        .iter()
        .map(|m| {
            let at = m[0].as_u64().ok_or_else(bad)? as usize;
            let mark = match m[1].as_str() {
                Some("phoneme") => Mark::Phoneme(m[2].as_str().ok_or_else(bad)?.to_owned()),
                Some("word") => Mark::Word {
                    char_index: m[2].as_u64().ok_or_else(bad)? as usize,
                    chars: m[3].as_u64().ok_or_else(bad)? as usize,
                },
                _ => return Err(bad()),
            };
            Ok((at, mark))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Spoken {
        sample_rate: s.sample_rate,
        samples,
        marks,
        version: s.version,
    })
}
