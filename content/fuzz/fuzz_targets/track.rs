#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(t) = lianpu_format::track::Track::parse(data) {
        let _ = t.duration_ms();
    }
});
