//! The drift benchmark of the clip clock: ten minutes of a playlist (the
//! demo attract loop's clip lengths unless given in milliseconds on the
//! command line) followed through simulated sound cards of several rates
//! and period sizes, at 60 frames a second. Prints the gap between the
//! clock and the true audio position.
//!
//! cargo run --release -p lianpu-anim --example clock_drift [MS ...]

use lianpu_anim::media_clock::{simulate, SimulatedCard};

fn main() {
    let mut clips: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    if clips.is_empty() {
        // The demo attract loop's five clips.
        clips = vec![4_200.0, 3_800.0, 5_480.0, 3_600.0, 4_000.0];
    }
    println!("10 min at 60 fps, clips {clips:?} ms, 1.5 s pauses");
    println!(
        "{:>8} {:>7} {:>9} {:>8} {:>14} {:>13} {:>12}",
        "ppm", "period", "frames", "max ms", "rms ms", "first/last 10%", "step err ms"
    );
    for period in [256u32, 1024, 4096] {
        for ppm in [-500.0, -50.0, 0.0, 50.0, 500.0] {
            let card = SimulatedCard {
                sample_rate: 48_000.0,
                period_frames: period,
                ppm,
                phase: 0.37,
            };
            let d = simulate(card, 60.0, &clips, 1_500.0, 600_000.0, 0.0);
            println!(
                "{ppm:>8} {period:>7} {:>9} {:>8.2} {:>14.2} {:>6.2}/{:<6.2} {:>12.3}",
                d.frames,
                d.max_ms,
                d.rms_ms,
                d.first_tenth_max_ms,
                d.last_tenth_max_ms,
                d.max_step_error_ms
            );
        }
    }
}
