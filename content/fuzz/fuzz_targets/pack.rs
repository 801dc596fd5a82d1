#![no_main]
use libfuzzer_sys::fuzz_target;

// Container, manifest, digests, every reader inside, and the signature.
fuzz_target!(|data: &[u8]| {
    if let Ok(p) = lianpu_format::pack::Pack::open(data) {
        let _ = p.validate_contents();
        let _ = p.verify_signature("RWQf6LRCGA9i53mlYecO4IzT51TGPpvWucNSCh1CBM0QTaLn73Y7GFO3");
    }
});
