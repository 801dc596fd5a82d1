#![no_main]
use libfuzzer_sys::fuzz_target;

// What a track decodes to stays within a small multiple of its bytes: no
// string may be shared to amplify it.
fuzz_target!(|data: &[u8]| {
    if let Ok(t) = lianpu_format::track::Track::parse(data) {
        let _ = t.duration_ms();
        let decoded: usize = t.audio.len()
            + t.keys
                .iter()
                .map(|k| {
                    k.caption_zh.len()
                        + k.caption_en.len()
                        + std::mem::size_of_val(&k.weights[..])
                        + std::mem::size_of_val(k)
                })
                .sum::<usize>();
        assert!(
            decoded <= 4 * data.len(),
            "{decoded} bytes decoded from {}",
            data.len()
        );
    }
});
