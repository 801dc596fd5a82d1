//! ALSA's own error printing, sent to the log. Without a card, alsa-lib
//! prints eight lines to stderr each time the player looks for one (every
//! 5 s: about 140,000 lines a day in the journal), beside the player's own
//! single line. Its thread-local handler (alsa-lib 1.1.6 and later) takes
//! them instead, at debug level: the detail stays for `LIANPU_LOG=info,alsa=debug`
//! and the journal gets the fault once, in the player's words.

use std::ffi::{c_char, c_int, CStr};

/// Sends ALSA's error lines raised on this thread to the log. Called on
/// the thread that opens the sound device, before each try.
pub fn to_log_on_this_thread() {
    // SAFETY: the handler has the type alsa-lib declares for it and reads
    // only the C strings it is handed.
    unsafe {
        alsa_sys::snd_lib_error_set_local(Some(to_log));
    }
}

/// The va_list of `fmt`'s arguments is left unread: its layout differs
/// between targets, and the format string with its place says enough.
unsafe extern "C" fn to_log(
    file: *const c_char,
    line: c_int,
    function: *const c_char,
    err: c_int,
    fmt: *const c_char,
    _args: *mut alsa_sys::__va_list_tag,
) {
    let text = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: alsa-lib passes NUL-terminated strings (or null).
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    tracing::debug!(
        target: "alsa",
        "{}:{line} ({}) {} [error {err}]",
        text(file),
        text(function),
        text(fmt).trim_end()
    );
}
