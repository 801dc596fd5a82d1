//! Content-pipeline benchmark (figures, not a test):
//!
//!     cargo run --release -p lianpu-content --example bench
//!
//! Builds the demo pack (four characters at the default 100,000 samples),
//! then one character at 2,000,000 samples in a child process so that its
//! peak memory is its own, and prints build time, samples bound per second,
//! bytes per node, pack size and peak memory as a table and as JSON.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use lianpu_content::build;
use lianpu_content::character::Options;
use lianpu_content::inspect;
use lianpu_content::Progress;
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize)]
struct Figures {
    scene: String,
    characters: usize,
    samples: usize,
    build_seconds: f64,
    bind_seconds: f64,
    samples_bound_per_second: f64,
    bytes_per_node_geometry: f64,
    bytes_per_node_per_scheme: f64,
    pack_bytes: usize,
    peak_memory_mib: f64,
}

fn peak_rss_mib() -> f64 {
    // VmHWM: the high-water mark of this process's resident memory.
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kib| kib / 1024.0)
}

fn measure(scene: &str, sources: &Path, samples: Option<usize>) -> Figures {
    let opts = Options {
        samples,
        ..Options::default()
    };
    let started = Instant::now();
    let built =
        build::build(sources, &opts, None, &Progress::hidden()).expect("the demo sources build");
    let build_seconds = started.elapsed().as_secs_f64();
    let summary = inspect::summarise(&built.bytes).expect("the pack reads back");
    let samples: usize = built.report.characters.iter().map(|c| c.samples).sum();
    let bind_seconds: f64 = built.report.characters.iter().map(|c| c.bind_seconds).sum();
    let nodes: f64 = summary.characters.iter().map(|c| c.nodes as f64).sum();
    let weighted = |f: &dyn Fn(&inspect::CharacterSummary) -> f64| {
        summary
            .characters
            .iter()
            .map(|c| f(c) * c.nodes as f64)
            .sum::<f64>()
            / nodes
    };
    Figures {
        scene: scene.into(),
        characters: summary.characters.len(),
        samples,
        build_seconds,
        bind_seconds,
        samples_bound_per_second: samples as f64 / bind_seconds,
        bytes_per_node_geometry: weighted(&|c| c.bytes_per_node_geometry),
        bytes_per_node_per_scheme: weighted(&|c| c.bytes_per_node_per_scheme),
        pack_bytes: built.bytes.len(),
        peak_memory_mib: peak_rss_mib(),
    }
}

fn main() {
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sources");
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--one") {
        // Child: one character at the given sample count; figures as JSON.
        let samples: usize = args[2].parse().expect("a sample count");
        let dir = tempfile::tempdir().unwrap();
        let character = demo
            .join("characters/guan-yu/character.toml")
            .canonicalize()
            .unwrap();
        let pack = dir.path().join("pack.toml");
        std::fs::write(&pack, format!("name = \"bench\"\nversion = \"1\"\nsequence = 1\ncreated = \"2026-01-01T00:00:00Z\"\ncharacters = [{:?}]\n", character.display().to_string())).unwrap();
        let f = measure(
            &format!("guan-yu at {samples} samples"),
            &pack,
            Some(samples),
        );
        println!("{}", serde_json::to_string(&f).unwrap());
        return;
    }
    let mut rows = vec![measure(
        "demo pack (4 characters, default samples)",
        &demo,
        None,
    )];
    let big = args
        .get(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2_000_000usize);
    let out = Command::new(std::env::current_exe().unwrap())
        .args(["--one", &big.to_string()])
        .output()
        .expect("the child runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    rows.push(serde_json::from_slice(&out.stdout).expect("the child prints its figures"));
    println!(
        "{:<44} {:>10} {:>9} {:>12} {:>8} {:>8} {:>11} {:>9}",
        "scene", "samples", "build s", "bound/s", "B/node", "B/n/sch", "pack bytes", "peak MiB"
    );
    for r in &rows {
        println!(
            "{:<44} {:>10} {:>9.2} {:>12.0} {:>8.2} {:>8.2} {:>11} {:>9.0}",
            r.scene,
            r.samples,
            r.build_seconds,
            r.samples_bound_per_second,
            r.bytes_per_node_geometry,
            r.bytes_per_node_per_scheme,
            r.pack_bytes,
            r.peak_memory_mib
        );
    }
    println!("{}", serde_json::to_string_pretty(&rows).unwrap());
}
