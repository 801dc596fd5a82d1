//! The metrics a fleet's Prometheus scrapes: served over real HTTP and
//! read back with a Prometheus text-format parser, first from figures set
//! here, then from a running headless show.

use crate::common;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::sync::Arc;

use lianpu_player::metrics::{serve, Metrics};
use prometheus_parse::{Scrape, Value};

fn scrape(addr: &str) -> Scrape {
    let mut s = TcpStream::connect(addr).unwrap();
    write!(s, "GET /metrics HTTP/1.0\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut response = String::new();
    s.read_to_string(&mut response).unwrap();
    let (head, body) = response.split_once("\r\n\r\n").unwrap();
    assert!(
        head.starts_with("HTTP/1.") && head.contains(" 200 "),
        "{head}"
    );
    assert!(
        head.to_ascii_lowercase().contains("openmetrics-text"),
        "{head}"
    );
    Scrape::parse(body.lines().map(|l| Ok(l.to_owned()))).unwrap()
}

fn value(s: &Scrape, name: &str) -> f64 {
    let sample = s
        .samples
        .iter()
        .find(|x| x.metric == name)
        .unwrap_or_else(|| {
            panic!(
                "no {name} in {:?}",
                s.samples.iter().map(|x| &x.metric).collect::<Vec<_>>()
            )
        });
    match &sample.value {
        Value::Counter(v) | Value::Gauge(v) | Value::Untyped(v) => *v,
        v => panic!("{name}: {v:?}"),
    }
}

/// `lianpu_gpu_bytes` of one part; 0 before the first frame sets it.
fn gpu_part(s: &Scrape, part: &str) -> f64 {
    s.samples
        .iter()
        .find(|x| x.metric == "lianpu_gpu_bytes" && x.labels.get("part") == Some(part))
        .map_or(0.0, |x| match &x.value {
            Value::Gauge(v) | Value::Untyped(v) => *v,
            v => panic!("lianpu_gpu_bytes: {v:?}"),
        })
}

#[test]
fn figures_set_are_the_figures_scraped() {
    let m = Arc::new(Metrics::new());
    m.frame(0.016, false, 1000);
    m.frame(0.017, false, 1200);
    m.frame(0.090, true, 900);
    let pack = common::demo_pack();
    m.set_pack(&pack.manifest, "current pack");
    m.import("installed");
    m.import("refused");
    m.import("refused");
    m.panel_connected.set(1);
    m.panel_garbled.set(7);
    m.gpu_memory(3_000_000, 22_369_620, 400_000);
    m.resident_bytes.set(90_000_000);
    let addr = serve("127.0.0.1:0", m.clone()).unwrap().to_string();
    let s = scrape(&addr);
    assert_eq!(value(&s, "lianpu_frames_total"), 3.0);
    assert_eq!(value(&s, "lianpu_deadline_misses_total"), 1.0);
    assert_eq!(value(&s, "lianpu_splats"), 900.0);
    assert_eq!(value(&s, "lianpu_panel_connected"), 1.0);
    assert_eq!(value(&s, "lianpu_panel_garbled_frames"), 7.0);
    assert_eq!(gpu_part(&s, "face"), 3_000_000.0);
    assert_eq!(gpu_part(&s, "paint"), 22_369_620.0);
    assert_eq!(gpu_part(&s, "layers"), 400_000.0);
    assert_eq!(value(&s, "lianpu_resident_bytes"), 90_000_000.0);
    let hist = s
        .samples
        .iter()
        .find(|x| x.metric == "lianpu_frame_seconds")
        .expect("the frame-time histogram");
    match &hist.value {
        Value::Histogram(buckets) => {
            let under = |le: f64| {
                buckets
                    .iter()
                    .find(|b| (b.less_than - le).abs() < 1e-9 || b.less_than > le)
                    .map(|b| b.count)
                    .unwrap()
            };
            assert_eq!(under(0.02), 2.0, "{buckets:?}");
            assert_eq!(buckets.last().unwrap().count, 3.0, "{buckets:?}");
        }
        v => panic!("{v:?}"),
    }
    let imports: Vec<(String, f64)> = s
        .samples
        .iter()
        .filter(|x| x.metric == "lianpu_imports_total")
        .map(|x| {
            let (Value::Counter(v) | Value::Untyped(v)) = x.value else {
                panic!("{:?}", x.value)
            };
            (x.labels.get("result").unwrap().to_string(), v)
        })
        .collect();
    assert!(imports.contains(&("refused".into(), 2.0)), "{imports:?}");
    assert!(imports.contains(&("installed".into(), 1.0)), "{imports:?}");
    let p = s
        .samples
        .iter()
        .find(|x| x.metric == "lianpu_pack")
        .unwrap();
    assert_eq!(p.labels.get("name"), Some(pack.manifest.name.as_str()));
    assert_eq!(p.labels.get("source"), Some("current pack"));
    assert!(value(&s, "lianpu_start_time_seconds") > 1.7e9);
    // A pack switch leaves one pack series, not two.
    m.set_pack(&pack.manifest, "installed while playing");
    let s = scrape(&addr);
    let packs: Vec<_> = s
        .samples
        .iter()
        .filter(|x| x.metric == "lianpu_pack")
        .collect();
    assert_eq!(packs.len(), 1);
    assert_eq!(
        packs[0].labels.get("source"),
        Some("installed while playing")
    );
}

/// `play` with `[metrics] listen` serves the running show's figures.
#[test]
fn a_running_show_is_scraped() {
    let dir = tempfile::tempdir().unwrap();
    let pack = dir.path().join("demo.lpk");
    std::fs::write(&pack, common::demo_pack_bytes()).unwrap();
    let config = dir.path().join("kiosk.toml");
    std::fs::write(&config, "[metrics]\nlisten = \"127.0.0.1:0\"\n").unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_lianpu-player"))
        .args([
            "play",
            "--headless",
            "--frames",
            "1000000",
            "--size",
            "32x18",
            "--pack",
        ])
        .arg(&pack)
        .arg("--config")
        .arg(&config)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let addr = lines
        .by_ref()
        .map_while(Result::ok)
        .find_map(|l| {
            l.strip_prefix("metrics: http://")
                .map(|a| a.trim_end_matches("/metrics").to_string())
        })
        .expect("the player says where its metrics are");
    // Until frames have been counted and the scheme's painting is bound
    // (the loader decodes it beside the character).
    let paint = |s: &Scrape| gpu_part(s, "paint");
    let mut frames = 0.0;
    for _ in 0..300 {
        let s = scrape(&addr);
        frames = value(&s, "lianpu_frames_total");
        if frames >= 10.0 && paint(&s) > 0.0 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let s = scrape(&addr);
    let _ = child.kill();
    let _ = child.wait();
    assert!(frames >= 10.0, "frames {frames}");
    assert!(value(&s, "lianpu_splats") > 0.0);
    // The demo's paintings are 2048² RGBA with their mips: the textures
    // count, beside the face's buffers and the overlay's.
    assert!(paint(&s) >= (2048 * 2048 * 4) as f64, "paint {}", paint(&s));
    assert!(gpu_part(&s, "face") > 0.0 && gpu_part(&s, "layers") > 0.0);
    assert!(value(&s, "lianpu_resident_bytes") > paint(&s) / 4.0);
    let p = s
        .samples
        .iter()
        .find(|x| x.metric == "lianpu_pack")
        .unwrap();
    assert_eq!(p.labels.get("source"), Some("the pack given with --pack"));
}
