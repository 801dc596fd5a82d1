//! The player's figures for a fleet's Prometheus: frame times and missed
//! deadlines, splats, memory (GPU by part, resident), the pack playing, the
//! panel, the sound, imports and uptime, in the Prometheus text format on `http://LISTEN/metrics`
//! (`[metrics] listen` in kiosk.toml; localhost in the shipped config).
//! The frame loop and the import thread update them; a thread of its own
//! answers scrapes.

use std::sync::atomic::AtomicU64;
use std::sync::Arc;

use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::Registry;

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct PackLabels {
    pub name: String,
    pub version: String,
    pub sequence: String,
    pub source: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct ImportLabels {
    /// installed, already_current or refused.
    pub result: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct GpuLabels {
    /// face (the tree, the cut's buffers), paint (the textures the face
    /// binds) or layers (captions, staff screen, crossfade, upscale).
    pub part: String,
}

/// Every figure the player exports.
pub struct Metrics {
    registry: Registry,
    pub frames: Counter,
    pub deadline_misses: Counter,
    pub frame_seconds: Histogram,
    pub splats: Gauge,
    pub gpu_bytes: Family<GpuLabels, Gauge>,
    pub resident_bytes: Gauge,
    pub pack: Family<PackLabels, Gauge>,
    pub panel_connected: Gauge,
    pub panel_garbled: Gauge,
    pub audio_open: Gauge,
    pub imports: Family<ImportLabels, Counter>,
    pub staff_messages: Counter,
    pub start_time: Gauge<f64, AtomicU64>,
}

impl Default for Metrics {
    fn default() -> Metrics {
        Metrics::new()
    }
}

impl Metrics {
    pub fn new() -> Metrics {
        let mut registry = Registry::with_prefix("lianpu");
        let frames = Counter::default();
        registry.register("frames", "Frames shown", frames.clone());
        let deadline_misses = Counter::default();
        registry.register(
            "deadline_misses",
            "Frames later than one and a half display intervals",
            deadline_misses.clone(),
        );
        // 2 ms to about 1 s: a 60 Hz frame is 16.7 ms, a stall is hundreds.
        let frame_seconds = Histogram::new(
            prometheus_client::metrics::histogram::exponential_buckets(0.002, 1.6, 14),
        );
        registry.register(
            "frame_seconds",
            "Time from one presented frame to the next",
            frame_seconds.clone(),
        );
        let splats = Gauge::default();
        registry.register("splats", "Splats drawn in the last frame", splats.clone());
        let gpu_bytes = Family::<GpuLabels, Gauge>::default();
        registry.register(
            "gpu_bytes",
            "GPU memory the show holds, by part (the render target is the display's)",
            gpu_bytes.clone(),
        );
        let resident_bytes = Gauge::default();
        registry.register(
            "resident_bytes",
            "The player's resident memory (RSS)",
            resident_bytes.clone(),
        );
        let pack = Family::<PackLabels, Gauge>::default();
        registry.register(
            "pack",
            "The pack playing (1), with its name, version, sequence and where it came from",
            pack.clone(),
        );
        let panel_connected = Gauge::default();
        registry.register(
            "panel_connected",
            "1 while the button panel is connected",
            panel_connected.clone(),
        );
        let panel_garbled = Gauge::default();
        registry.register(
            "panel_garbled_frames",
            "Garbled frames read from the panel's serial line in its current connection",
            panel_garbled.clone(),
        );
        let audio_open = Gauge::default();
        registry.register(
            "audio_device_open",
            "1 while a sound device is open",
            audio_open.clone(),
        );
        let imports = Family::<ImportLabels, Counter>::default();
        registry.register(
            "imports",
            "Packs imported from the import directory, by result",
            imports.clone(),
        );
        let staff_messages = Counter::default();
        registry.register(
            "staff_messages",
            "Messages for staff (faults, refusals, what came back), on the staff screen and in the log",
            staff_messages.clone(),
        );
        let start_time = Gauge::<f64, AtomicU64>::default();
        registry.register(
            "start_time_seconds",
            "When the player started, seconds since 1970 (a change is a restart)",
            start_time.clone(),
        );
        start_time.set(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64()),
        );
        Metrics {
            registry,
            frames,
            deadline_misses,
            frame_seconds,
            splats,
            gpu_bytes,
            resident_bytes,
            pack,
            panel_connected,
            panel_garbled,
            audio_open,
            imports,
            staff_messages,
            start_time,
        }
    }

    /// A frame was presented `seconds` after the one before it.
    pub fn frame(&self, seconds: f32, missed: bool, splats: u32) {
        self.frames.inc();
        if missed {
            self.deadline_misses.inc();
        }
        self.frame_seconds.observe(seconds as f64);
        self.splats.set(splats as i64);
    }

    /// What the show holds on the GPU, by part.
    pub fn gpu_memory(&self, face: u64, paint: u64, layers: u64) {
        for (part, bytes) in [("face", face), ("paint", paint), ("layers", layers)] {
            self.gpu_bytes
                .get_or_create(&GpuLabels { part: part.into() })
                .set(bytes as i64);
        }
    }

    /// The pack now playing.
    pub fn set_pack(&self, m: &lianpu_format::pack::Manifest, source: &str) {
        self.pack.clear();
        self.pack
            .get_or_create(&PackLabels {
                name: m.name.clone(),
                version: m.version.clone(),
                sequence: m.sequence.to_string(),
                source: source.to_string(),
            })
            .set(1);
    }

    pub fn import(&self, result: &str) {
        self.imports
            .get_or_create(&ImportLabels {
                result: result.into(),
            })
            .inc();
    }

    /// The text a scrape gets.
    pub fn encode(&self) -> String {
        let mut out = String::new();
        prometheus_client::encoding::text::encode(&mut out, &self.registry)
            .expect("writing to a String does not fail");
        out
    }
}

/// Answers `GET /metrics` on `listen` from a thread of its own; returns
/// the address it is bound to (`listen` may ask for port 0).
pub fn serve(listen: &str, metrics: Arc<Metrics>) -> Result<std::net::SocketAddr, String> {
    let server = tiny_http::Server::http(listen)
        .map_err(|e| format!("metrics: cannot listen on {listen}: {e}"))?;
    let addr = server
        .server_addr()
        .to_ip()
        .ok_or_else(|| format!("metrics: {listen} is not an IP address"))?;
    std::thread::Builder::new()
        .name("lianpu-metrics".into())
        .spawn(move || {
            for request in server.incoming_requests() {
                let response = if request.url() == "/metrics" {
                    let header = tiny_http::Header::from_bytes(
                        &b"Content-Type"[..],
                        &b"application/openmetrics-text; version=1.0.0; charset=utf-8"[..],
                    )
                    .expect("a valid header");
                    tiny_http::Response::from_string(metrics.encode()).with_header(header)
                } else {
                    tiny_http::Response::from_string("see /metrics\n").with_status_code(404)
                };
                if let Err(e) = request.respond(response) {
                    tracing::debug!("metrics: a scrape was cut short: {e}");
                }
            }
        })
        .map_err(|e| format!("metrics: no thread: {e}"))?;
    tracing::info!("metrics on http://{addr}/metrics");
    Ok(addr)
}
