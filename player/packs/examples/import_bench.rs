//! Import figures: time, throughput and peak memory of importing the demo
//! pack and a large pack (the demo's with one clip's sound padded out to
//! the size asked for), each into an empty library on the same disk, in a
//! child process of its own so that its peak resident memory is the
//! import's alone.
//!
//! ```sh
//! cargo run --release -p lianpu-packs --example import_bench -- --gigabytes 1
//! ```

use std::path::{Path, PathBuf};
use std::time::Instant;

use lianpu_content::packing::assemble;
use lianpu_content::signing::{keygen, SecretKey};
use lianpu_format::pack::Pack;
use lianpu_packs::{import, Library, Policy, TrustedKey};

/// A line of this process's `/proc/self/status`, bytes.
fn status(field: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(field))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map_or(0, |kib| kib * 1024)
}

/// The child: imports `pack` into `library`, prints seconds and peak RSS.
fn child(pack: &Path, library: &Path, key: &Path) {
    let policy = Policy {
        exhibit: None,
        keys: vec![TrustedKey {
            name: "bench".into(),
            text: std::fs::read_to_string(key).unwrap(),
        }],
    };
    let lib = Library::open(library).unwrap();
    // Anonymous memory (heap, stacks) has no peak figure of its own:
    // sampled. VmHWM also counts the staged pack's mapped pages, which
    // the kernel drops first when memory is short.
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let sampler = {
        let done = done.clone();
        std::thread::spawn(move || {
            let mut peak = 0;
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                peak = peak.max(status("RssAnon:"));
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
            peak
        })
    };
    let t0 = Instant::now();
    import(&lib, pack, &policy, false, &mut |_| {}).unwrap();
    let seconds = t0.elapsed().as_secs_f64();
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let anon = sampler.join().unwrap();
    println!("{seconds} {anon} {}", status("VmHWM:"));
}

/// A WAV of `bytes` of silence (16-bit mono, 48 kHz).
fn silence(bytes: u64) -> Vec<u8> {
    let data = bytes.saturating_sub(44) & !1;
    let mut v = Vec::with_capacity(44 + data as usize);
    v.extend_from_slice(b"RIFF");
    v.extend_from_slice(&((36 + data) as u32).to_le_bytes());
    v.extend_from_slice(b"WAVEfmt ");
    v.extend_from_slice(&16u32.to_le_bytes());
    v.extend_from_slice(&1u16.to_le_bytes());
    v.extend_from_slice(&1u16.to_le_bytes());
    v.extend_from_slice(&48_000u32.to_le_bytes());
    v.extend_from_slice(&96_000u32.to_le_bytes());
    v.extend_from_slice(&2u16.to_le_bytes());
    v.extend_from_slice(&16u16.to_le_bytes());
    v.extend_from_slice(b"data");
    v.extend_from_slice(&(data as u32).to_le_bytes());
    v.resize(44 + data as usize, 0);
    v
}

/// The demo pack signed with `key`, its largest WAV grown so the pack is
/// about `total` bytes (or as it is, for `None`).
fn pack(key: &SecretKey, total: Option<u64>) -> Vec<u8> {
    let demo = Pack::open(lianpu_content::build::demo_pack_for_tests()).unwrap();
    let mut m = demo.manifest.clone();
    let mut files: Vec<(String, Vec<u8>)> = m
        .files
        .iter()
        .map(|f| (f.path.clone(), demo.file(&f.path).unwrap().to_vec()))
        .collect();
    if let Some(total) = total {
        let now: u64 = files.iter().map(|(_, b)| b.len() as u64).sum();
        let (i, _) = files
            .iter()
            .enumerate()
            .filter(|(_, (p, _))| p.ends_with(".wav"))
            .max_by_key(|(_, (_, b))| b.len())
            .expect("the demo has sound");
        let grown = files[i].1.len() as u64 + total.saturating_sub(now);
        files[i].1 = silence(grown);
        m.files = lianpu_content::packing::file_entries(&files);
        // A later release than the plain one, so either can follow the other.
        m.sequence += 1;
    }
    assemble(&m, &files, Some(key), 0).unwrap()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("child") {
        return child(
            Path::new(&args[2]),
            Path::new(&args[3]),
            Path::new(&args[4]),
        );
    }
    let gigabytes: f64 = args
        .iter()
        .position(|a| a == "--gigabytes")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(1.0);
    let dir = tempfile::tempdir_in(std::env::var("BENCH_DIR").unwrap_or_else(|_| "target".into()))
        .unwrap();
    // --keep DIR: leave the packs and the public key there (for a run of
    // the player importing while it plays).
    let keep = args
        .iter()
        .position(|a| a == "--keep")
        .and_then(|i| args.get(i + 1))
        .map(PathBuf::from);
    let (public, secret) = keygen(None).unwrap();
    let key_path = dir.path().join("bench.pub");
    std::fs::write(&key_path, public).unwrap();
    let secret = SecretKey::from_text(&secret, None).unwrap();
    println!(
        "import into an empty library on the same disk ({}), one child process each:",
        dir.path().display()
    );
    println!(
        "{:>12}  {:>8}  {:>9}  {:>15}  {:>25}",
        "pack bytes", "seconds", "MB/s", "peak anon MiB", "peak RSS MiB (with maps)"
    );
    let sizes = [None, Some((gigabytes * 1e9) as u64)];
    for (n, size) in sizes.into_iter().enumerate() {
        let bytes = pack(&secret, size);
        let path: PathBuf = dir.path().join(format!("pack-{n}.lpk"));
        std::fs::write(&path, &bytes).unwrap();
        let len = bytes.len() as u64;
        drop(bytes);
        // Cold reads would measure the disk; the page cache holds the
        // pack just written, as it would a stick's read at USB speed once.
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["child"])
            .arg(&path)
            .arg(dir.path().join(format!("library-{n}")))
            .arg(&key_path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8_lossy(&out.stdout);
        let f: Vec<f64> = text
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        println!(
            "{len:>12}  {:>8.2}  {:>9.0}  {:>15.1}  {:>25.1}",
            f[0],
            len as f64 / f[0] / 1e6,
            f[1] / (1024.0 * 1024.0),
            f[2] / (1024.0 * 1024.0)
        );
        match &keep {
            Some(k) => {
                std::fs::create_dir_all(k).unwrap();
                std::fs::rename(&path, k.join(format!("pack-{n}.lpk"))).unwrap();
                std::fs::copy(&key_path, k.join("bench.pub")).unwrap();
            }
            None => std::fs::remove_file(&path).unwrap(),
        }
        let _ = std::fs::remove_dir_all(dir.path().join(format!("library-{n}")));
    }
}
