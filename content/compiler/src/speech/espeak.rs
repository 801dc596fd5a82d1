//! espeak-ng, loaded when a clip asks for speech: `libespeak-ng.so.1`
//! (Debian's `espeak-ng`), opened at run time so that the compiler builds
//! and compiles every other clip on a machine without it.
//!
//! The library keeps one voice, one callback and its buffers for the whole
//! process, so it is loaded and initialised once and never unloaded, and
//! every call into it holds [`ESPEAK`]'s lock: a process-wide lock for a
//! process-wide library, not state of ours. (Two tests loading, speaking
//! and unloading it at once crashed it.)

use std::ffi::{c_char, c_int, c_short, c_uint, c_void, CStr, CString};
use std::sync::Mutex;

use libloading::Library;

/// What espeak-ng said a stretch of its output was.
#[derive(Clone, Debug, PartialEq)]
pub enum Mark {
    /// A phoneme (espeak-ng's mnemonic, as `phonemes` lists them) starting
    /// at this sample.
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
}

#[derive(Debug, thiserror::Error)]
pub enum EspeakError {
    #[error(
        "espeak-ng is not installed ({0}); speech clips need it: on Debian, apt-get install espeak-ng"
    )]
    Missing(String),
    #[error("espeak-ng did not start: its voice data is missing or unreadable (espeak_Initialize gave {0})")]
    NoData(c_int),
    #[error("espeak-ng has no voice {0:?}")]
    UnknownVoice(String),
    #[error("espeak-ng could not speak the text (error {0})")]
    Synth(c_int),
}

/// The library, once loaded and initialised.
struct Loaded {
    lib: Library,
    sample_rate: u32,
}

static ESPEAK: Mutex<Option<Loaded>> = Mutex::new(None);

fn locked() -> std::sync::MutexGuard<'static, Option<Loaded>> {
    ESPEAK.lock().unwrap_or_else(|p| p.into_inner())
}

const AUDIO_OUTPUT_SYNCHRONOUS: c_int = 2;
const INITIALIZE_PHONEME_EVENTS: c_int = 0x0001;
// Without it espeak-ng calls exit() when its data is missing.
const INITIALIZE_DONT_EXIT: c_int = 0x8000;
const POS_CHARACTER: c_int = 1;
const CHARS_UTF8: c_uint = 1;
const PARAM_RATE: c_int = 1;
const PARAM_PITCH: c_int = 3;

const EVENT_LIST_TERMINATED: c_int = 0;
const EVENT_WORD: c_int = 1;
const EVENT_PHONEME: c_int = 7;

// Every field keeps speak_lib.h's layout; not all are read.
#[allow(dead_code)]
#[repr(C)]
union EventId {
    number: c_int,
    name: *const c_char,
    string: [c_char; 8],
}

/// `espeak_EVENT` of speak_lib.h.
#[allow(dead_code)]
#[repr(C)]
struct Event {
    kind: c_int,
    unique_identifier: c_uint,
    text_position: c_int,
    length: c_int,
    audio_position: c_int,
    sample: c_int,
    user_data: *mut c_void,
    id: EventId,
}

/// `espeak_VOICE` of speak_lib.h.
#[allow(dead_code)]
#[repr(C)]
struct VoiceInfo {
    name: *const c_char,
    languages: *const c_char,
    identifier: *const c_char,
    gender: u8,
    age: u8,
    variant: u8,
    xx1: u8,
    score: c_int,
    spare: *mut c_void,
}

type SynthCallback = extern "C" fn(*mut c_short, c_int, *mut Event) -> c_int;

/// Where the callback writes: handed to espeak-ng as the synthesis's user
/// data, which it gives back with every event.
struct Collector {
    samples: Vec<i16>,
    marks: Vec<(usize, Mark)>,
}

extern "C" fn collect(wav: *mut c_short, count: c_int, events: *mut Event) -> c_int {
    // SAFETY: espeak-ng passes a list of events ended by a terminator,
    // each carrying the user data given to espeak_Synth (a live
    // Collector), and `count` samples at `wav` (none when it is null).
    unsafe {
        let Some(first) = events.as_ref() else {
            return 0;
        };
        let Some(c) = (first.user_data as *mut Collector).as_mut() else {
            return 0;
        };
        if !wav.is_null() && count > 0 {
            c.samples
                .extend_from_slice(std::slice::from_raw_parts(wav, count as usize));
        }
        let mut e = events;
        while (*e).kind != EVENT_LIST_TERMINATED {
            let ev = &*e;
            let at = ev.sample.max(0) as usize;
            match ev.kind {
                EVENT_PHONEME => {
                    let bytes: Vec<u8> = ev
                        .id
                        .string
                        .iter()
                        .take_while(|&&b| b != 0)
                        .map(|&b| b as u8)
                        .collect();
                    c.marks.push((
                        at,
                        Mark::Phoneme(String::from_utf8_lossy(&bytes).into_owned()),
                    ));
                }
                EVENT_WORD => c.marks.push((
                    at,
                    Mark::Word {
                        // espeak-ng counts characters from 1.
                        char_index: (ev.text_position.max(1) - 1) as usize,
                        chars: ev.length.max(0) as usize,
                    },
                )),
                _ => {}
            }
            e = e.add(1);
        }
    }
    0
}

/// espeak-ng, loaded: each call takes the library's lock.
pub struct Espeak {
    sample_rate: u32,
}

impl Espeak {
    /// Loads the library and its data the first time; fails in plain
    /// words where either is missing.
    pub fn open() -> Result<Espeak, EspeakError> {
        let mut held = locked();
        if let Some(l) = held.as_ref() {
            return Ok(Espeak {
                sample_rate: l.sample_rate,
            });
        }
        // SAFETY: loading a C library runs its initialisers; espeak-ng's
        // have no preconditions.
        let lib = unsafe { Library::new("libespeak-ng.so.1") }
            .map_err(|e| EspeakError::Missing(e.to_string()))?;
        // SAFETY: the signature of espeak_Initialize in speak_lib.h.
        let rate = unsafe {
            let init: libloading::Symbol<
                unsafe extern "C" fn(c_int, c_int, *const c_char, c_int) -> c_int,
            > = lib
                .get(b"espeak_Initialize\0")
                .map_err(|e| EspeakError::Missing(e.to_string()))?;
            init(
                AUDIO_OUTPUT_SYNCHRONOUS,
                0,
                std::ptr::null(),
                INITIALIZE_PHONEME_EVENTS | INITIALIZE_DONT_EXIT,
            )
        };
        if rate <= 0 {
            return Err(EspeakError::NoData(rate));
        }
        *held = Some(Loaded {
            lib,
            sample_rate: rate as u32,
        });
        Ok(Espeak {
            sample_rate: rate as u32,
        })
    }

    /// Whether espeak-ng has this voice: a voice file or language
    /// (`cmn-latn-pinyin`, `en-us`), with an optional `+variant` from its
    /// variants folder. espeak_SetVoiceByName accepts any name, so the
    /// voices are looked up.
    pub fn has_voice(&self, voice: &str) -> Result<bool, EspeakError> {
        let (base, variant) = match voice.split_once('+') {
            Some((b, v)) => (b, Some(v)),
            None => (voice, None),
        };
        let held = locked();
        let lib = &held.as_ref().expect("opened before use").lib;
        let list = symbol::<unsafe extern "C" fn(*const c_void) -> *const *const VoiceInfo>(
            lib,
            b"espeak_ListVoices\0",
        )?;
        let mut found = false;
        // SAFETY: espeak_ListVoices(NULL) returns a NULL-terminated array
        // of voices, each with NUL-terminated strings; `languages` is a
        // list of (priority byte, NUL-terminated name) ended by a zero byte.
        unsafe {
            let mut v = list(std::ptr::null());
            while !v.is_null() && !(*v).is_null() {
                let info = &**v;
                if !info.identifier.is_null() {
                    let id = CStr::from_ptr(info.identifier).to_string_lossy();
                    found |= id
                        .rsplit('/')
                        .next()
                        .is_some_and(|f| f.eq_ignore_ascii_case(base));
                }
                let mut l = info.languages;
                while !l.is_null() && *l != 0 {
                    let name = CStr::from_ptr(l.add(1));
                    found |= name.to_string_lossy().eq_ignore_ascii_case(base);
                    l = l.add(2 + name.to_bytes().len());
                }
                v = v.add(1);
            }
        }
        if let (true, Some(variant)) = (found, variant) {
            found = data_path(lib).is_some_and(|d| d.join("voices/!v").join(variant).is_file());
        }
        Ok(found)
    }

    /// Speaks `text` (UTF-8) in `voice` at `rate` words a minute and
    /// `pitch` (0-99): the samples and where each phoneme and word starts.
    pub fn speak(
        &self,
        text: &str,
        voice: &str,
        rate: u32,
        pitch: u32,
    ) -> Result<Spoken, EspeakError> {
        let held = locked();
        let lib = &held.as_ref().expect("opened before use").lib;
        let name = CString::new(voice).map_err(|_| EspeakError::UnknownVoice(voice.into()))?;
        let set_voice = symbol::<unsafe extern "C" fn(*const c_char) -> c_int>(
            lib,
            b"espeak_SetVoiceByName\0",
        )?;
        let set_param = symbol::<unsafe extern "C" fn(c_int, c_int, c_int) -> c_int>(
            lib,
            b"espeak_SetParameter\0",
        )?;
        let set_callback =
            symbol::<unsafe extern "C" fn(SynthCallback)>(lib, b"espeak_SetSynthCallback\0")?;
        #[allow(clippy::type_complexity)]
        let synth = symbol::<
            unsafe extern "C" fn(
                *const c_void,
                usize,
                c_uint,
                c_int,
                c_uint,
                c_uint,
                *mut c_uint,
                *mut c_void,
            ) -> c_int,
        >(lib, b"espeak_Synth\0")?;
        let text = CString::new(text).map_err(|_| EspeakError::Synth(-1))?;
        let mut collector = Collector {
            samples: Vec::new(),
            marks: Vec::new(),
        };
        // SAFETY: speak_lib.h's signatures; NUL-terminated strings; the
        // collector outlives the synchronous synthesis, the only time the
        // callback runs with it.
        let rc = unsafe {
            if set_voice(name.as_ptr()) != 0 {
                return Err(EspeakError::UnknownVoice(voice.into()));
            }
            set_param(PARAM_RATE, rate as c_int, 0);
            set_param(PARAM_PITCH, pitch as c_int, 0);
            set_callback(collect);
            synth(
                text.as_ptr() as *const c_void,
                text.as_bytes_with_nul().len(),
                0,
                POS_CHARACTER,
                0,
                CHARS_UTF8,
                std::ptr::null_mut(),
                &mut collector as *mut Collector as *mut c_void,
            )
        };
        if rc != 0 {
            return Err(EspeakError::Synth(rc));
        }
        Ok(Spoken {
            sample_rate: self.sample_rate,
            samples: collector.samples,
            marks: collector.marks,
        })
    }

    /// espeak-ng's version, for reports.
    pub fn version(&self) -> String {
        let held = locked();
        let lib = &held.as_ref().expect("opened before use").lib;
        let Ok(info) = symbol::<unsafe extern "C" fn(*mut *const c_char) -> *const c_char>(
            lib,
            b"espeak_Info\0",
        ) else {
            return "unknown".into();
        };
        // SAFETY: espeak_Info returns a static NUL-terminated string.
        unsafe {
            let v = info(std::ptr::null_mut());
            if v.is_null() {
                "unknown".into()
            } else {
                CStr::from_ptr(v).to_string_lossy().into_owned()
            }
        }
    }
}

fn symbol<'a, T>(lib: &'a Library, name: &[u8]) -> Result<libloading::Symbol<'a, T>, EspeakError> {
    // SAFETY: each caller names the type of the symbol as speak_lib.h
    // declares it.
    unsafe { lib.get(name) }.map_err(|e| EspeakError::Missing(e.to_string()))
}

/// espeak-ng's data folder.
fn data_path(lib: &Library) -> Option<std::path::PathBuf> {
    let info =
        symbol::<unsafe extern "C" fn(*mut *const c_char) -> *const c_char>(lib, b"espeak_Info\0")
            .ok()?;
    let mut path: *const c_char = std::ptr::null();
    // SAFETY: espeak_Info writes a pointer to a static NUL-terminated path
    // where it is given somewhere to write it.
    unsafe {
        info(&mut path);
        (!path.is_null()).then(|| CStr::from_ptr(path).to_string_lossy().into_owned().into())
    }
}
