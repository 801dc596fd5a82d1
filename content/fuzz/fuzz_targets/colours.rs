#![no_main]
use libfuzzer_sys::fuzz_target;

// The first 12 bytes choose the tree id and node count to check against.
fuzz_target!(|data: &[u8]| {
    if data.len() < 12 {
        return;
    }
    let id = u64::from_le_bytes(data[..8].try_into().unwrap());
    let count = u32::from_le_bytes(data[8..12].try_into().unwrap()) as usize;
    if let Ok(c) = lianpu_format::colours::ColourColumn::parse(&data[12..], id, count) {
        let _ = c.get(count.saturating_sub(1));
    }
});
