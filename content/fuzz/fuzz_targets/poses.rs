#![no_main]
use libfuzzer_sys::fuzz_target;

// What a pose library decodes to stays within a small multiple of its
// bytes: no table may be shared to amplify it.
fuzz_target!(|data: &[u8]| {
    if let Ok(lib) = lianpu_format::poses::PoseLibrary::parse(data) {
        let decoded: usize = lib
            .poses
            .iter()
            .map(|p| {
                std::mem::size_of_val(&p.displacements[..])
                    + std::mem::size_of_val(&p.residuals[..])
                    + p.name.len()
                    + std::mem::size_of_val(p)
            })
            .sum();
        assert!(
            decoded <= 4 * data.len(),
            "{decoded} bytes decoded from {}",
            data.len()
        );
    }
});
