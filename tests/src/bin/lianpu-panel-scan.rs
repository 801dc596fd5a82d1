//! Figures: the panel logic's time per 1 kHz poll (scan, debounce, report
//! and frame generation) in the host build. Run it with --release.

use std::time::Instant;

use lianpu_panel_protocol::debounce::DebounceConfig;
use lianpu_panel_protocol::frame::{self, MAX_FRAME};
use lianpu_panel_protocol::panel::PanelCore;

fn main() {
    let polls: u32 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2_000_000);
    let mut core = PanelCore::new([0, 1, 0], 7, DebounceConfig::default());
    let mut buf = [0u8; MAX_FRAME];
    let mut bytes = 0usize;
    let mut reports = 0usize;
    let start = Instant::now();
    for t in 0..polls {
        // A button changes every 20 polls: far busier than any visitor.
        let raw = if (t / 20) % 2 == 0 {
            1 << (t / 40 % 7)
        } else {
            0
        };
        let (msgs, report) = core.scan(std::hint::black_box(raw), t);
        for m in &msgs {
            bytes += frame::encode(m, &mut buf);
        }
        reports += report.map(|r| r.encode().len()).unwrap_or(0);
    }
    let ns = start.elapsed().as_nanos() as f64 / polls as f64;
    println!(
        "panel logic, host build: {polls} polls, {ns:.1} ns per poll (scan, debounce, HID report, framing); {bytes} serial bytes, {reports} HID bytes"
    );
}
