#![no_main]
use lianpu_format::tree::{NodeKind, SplatTree};
use libfuzzer_sys::fuzz_target;

// Parse, then walk every node as the player would.
fuzz_target!(|data: &[u8]| {
    if let Ok(t) = SplatTree::parse(data) {
        for i in 0..t.node_count() {
            let n = t.node(i);
            if n.kind != NodeKind::Sub {
                let _ = t.upper(n.upper);
            }
        }
        let _ = t.first_children();
        let _ = t.complete_levels(data.len() / 2);
    }
});
