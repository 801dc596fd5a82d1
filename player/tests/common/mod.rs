//! The demo pack, built once per test binary (at the smallest sample count,
//! for speed), loaded as the player loads packs.

#![allow(dead_code)]

use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::UnixDatagram;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use lianpu_player::library::{Character, LoadedPack};
use lianpu_render::{Face, Gpu, Renderer, OFFSCREEN_FORMAT};

pub fn demo_pack_bytes() -> &'static [u8] {
    lianpu_content::build::demo_pack_for_tests()
}

pub fn demo_pack() -> Arc<LoadedPack> {
    Arc::new(LoadedPack::from_bytes(Arc::new(demo_pack_bytes()), "demo pack", None).unwrap())
}

/// `bytes` loaded as the player loads a pack (unsigned), named `what`.
pub fn loaded_pack(bytes: Vec<u8>, what: &str) -> Arc<LoadedPack> {
    Arc::new(LoadedPack::from_bytes(Arc::new(bytes.leak() as &[u8]), what, None).unwrap())
}

/// Writes `path`.png for a person to look at when LIANPU_TEST_PICTURES names a folder.
pub fn keep_picture(name: &str, width: u32, height: u32, rgba: &[u8]) {
    if let Ok(dir) = std::env::var("LIANPU_TEST_PICTURES") {
        let path = std::path::Path::new(&dir).join(format!("{name}.png"));
        lianpu_player::offscreen::write_png(&path, width, height, rgba).unwrap();
    }
}

pub struct Rig {
    pub gpu: Gpu,
    pub renderer: Renderer,
    pub pack: Arc<LoadedPack>,
}

pub fn rig() -> Rig {
    let gpu = Gpu::new().expect("a GPU adapter (CI installs mesa-vulkan-drivers)");
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    Rig {
        gpu,
        renderer,
        pack: demo_pack(),
    }
}

impl Rig {
    /// `pack` on a device whose bindings hold at most `bytes` (as a smaller
    /// GPU's do).
    pub fn with_binding_limit(pack: Arc<LoadedPack>, bytes: u64) -> Rig {
        let gpu = Gpu::with_binding_limit(bytes).unwrap();
        let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
        Rig {
            gpu,
            renderer,
            pack,
        }
    }

    pub fn character(&self, id: &str) -> Character {
        Character::load(&self.pack, id).unwrap()
    }

    pub fn face(&self, ch: &Character, scheme: &str) -> Face {
        self.face_on(&self.gpu, &self.renderer, ch, scheme)
    }

    /// `ch`'s face in `scheme` on another device or renderer.
    pub fn face_on(&self, gpu: &Gpu, renderer: &Renderer, ch: &Character, scheme: &str) -> Face {
        let tree = self.pack.tree(&ch.entry).unwrap();
        Face::new(
            gpu,
            renderer,
            &tree,
            &ch.colours(&self.pack, scheme).unwrap(),
        )
        .unwrap()
    }
}

/// The clear colour as an sRGB target stores it.
pub fn background() -> [u8; 3] {
    let enc = |c: f64| {
        let s = if c <= 0.0031308 {
            12.92 * c
        } else {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    };
    lianpu_render::BACKGROUND.map(enc)
}

/// Anything but the clear colour (dark paint included) is the face.
pub fn is_face(p: &[u8]) -> bool {
    let bg = background();
    (0..3).any(|k| p[k].abs_diff(bg[k]) > 3)
}

pub fn coverage(rgba: &[u8]) -> f64 {
    rgba.chunks_exact(4).filter(|p| is_face(p)).count() as f64 / (rgba.len() / 4) as f64
}

pub fn read_png(path: &std::path::Path) -> Option<(u32, u32, Vec<u8>)> {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).ok()?));
    let mut reader = decoder.read_info().ok()?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).ok()?;
    buf.truncate(info.buffer_size());
    Some((info.width, info.height, buf))
}

/// Compares `rgba` with `tests/golden/NAME.png` over the pixels where
/// `counts` holds in either picture; `LIANPU_BLESS=1` writes the golden
/// instead (after a deliberate change to the renderer or the content). On
/// failure, `NAME-actual.png` and `NAME-difference.png` are written next to
/// the golden.
pub fn assert_golden(name: &str, w: u32, h: u32, rgba: &[u8], counts: fn(&[u8]) -> bool) {
    assert_golden_as(name, "", w, h, rgba, counts)
}

/// As `assert_golden`, for another way of drawing the same picture: it is
/// judged against the same golden, and on failure writes
/// `NAME-HOW-actual.png` and `NAME-HOW-difference.png` beside it.
pub fn assert_golden_as(
    name: &str,
    how: &str,
    w: u32,
    h: u32,
    rgba: &[u8],
    counts: fn(&[u8]) -> bool,
) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let path = dir.join(format!("{name}.png"));
    let name = &if how.is_empty() {
        name.to_owned()
    } else {
        format!("{name}-{how}")
    };
    // Only the primary drawing makes the golden; the others are judged.
    if std::env::var_os("LIANPU_BLESS").is_some() && how.is_empty() {
        lianpu_player::offscreen::write_png(&path, w, h, rgba).unwrap();
        return;
    }
    let (gw, gh, golden) = read_png(&path).unwrap_or_else(|| {
        panic!(
            "{} is missing: run with LIANPU_BLESS=1 to make it",
            path.display()
        )
    });
    assert_eq!((gw, gh), (w, h), "{name}: golden size");
    let mut far = 0usize;
    let mut sum = 0u64;
    let mut counted = 0usize;
    let mut difference = Vec::with_capacity(rgba.len());
    for (a, b) in rgba.chunks_exact(4).zip(golden.chunks_exact(4)) {
        let d = (0..3).map(|k| a[k].abs_diff(b[k])).max().unwrap();
        difference.extend([
            d.saturating_mul(4),
            d.saturating_mul(4),
            d.saturating_mul(4),
            255,
        ]);
        if counts(a) || counts(b) {
            counted += 1;
            sum += d as u64;
            if d > 48 {
                far += 1;
            }
        }
    }
    let mean = sum as f64 / counted.max(1) as f64;
    keep_picture(&format!("golden-{name}"), w, h, rgba);
    let ok = counted > 0 && mean < 3.0 && far * 50 < counted;
    if !ok {
        let actual = dir.join(format!("{name}-actual.png"));
        let diff = dir.join(format!("{name}-difference.png"));
        lianpu_player::offscreen::write_png(&actual, w, h, rgba).unwrap();
        lianpu_player::offscreen::write_png(&diff, w, h, &difference).unwrap();
        panic!(
            "{name}: mean difference {mean:.2} levels over {counted} pixels, {far} far off (golden {}; see {} and {})",
            path.display(),
            actual.display(),
            diff.display()
        );
    }
}

/// Whether `program` is on the PATH.
pub fn installed(program: &str) -> bool {
    std::process::Command::new("sh")
        .args(["-c", &format!("command -v {program}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// A compositor's and its client's stderr, without wlroots' headless
/// backend's noise ("Basic output test failed", said for every output).
pub fn compositor_log(stderr: &[u8]) -> String {
    String::from_utf8_lossy(stderr)
        .lines()
        .filter(|l| !l.contains("Basic output test failed"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// What the player told systemd on a notify socket of the test's own (as
/// systemd gives a `Type=notify` unit one), as it arrived. The socket may
/// be written by anyone, for a player run as another user.
pub struct Notify {
    socket: UnixDatagram,
    pub said: Vec<(Instant, String)>,
}

impl Notify {
    pub fn bind(path: &Path) -> Notify {
        let _ = std::fs::remove_file(path);
        let socket = UnixDatagram::bind(path).unwrap();
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o666)).unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        Notify {
            socket,
            said: Vec::new(),
        }
    }

    pub fn receive_for(&mut self, d: Duration) {
        let until = Instant::now() + d;
        let mut buf = [0u8; 1024];
        while Instant::now() < until {
            if let Ok(n) = self.socket.recv(&mut buf) {
                self.said.push((
                    Instant::now(),
                    String::from_utf8_lossy(&buf[..n]).into_owned(),
                ));
            }
        }
    }

    /// Waits (at most `within`) for a message holding `what` that came
    /// after `after`; the time it came.
    pub fn wait_for(&mut self, what: &str, after: Instant, within: Duration) -> Option<Instant> {
        let until = Instant::now() + within;
        loop {
            if let Some((t, _)) = self
                .said
                .iter()
                .find(|(t, m)| *t >= after && m.contains(what))
            {
                return Some(*t);
            }
            if Instant::now() >= until {
                return None;
            }
            self.receive_for(Duration::from_millis(200));
        }
    }

    pub fn pings_between(&self, from: Instant, to: Instant) -> usize {
        self.said
            .iter()
            .filter(|(t, m)| *t >= from && *t <= to && m.contains("WATCHDOG=1"))
            .count()
    }

    pub fn statuses(&self) -> Vec<String> {
        self.said
            .iter()
            .flat_map(|(_, m)| m.lines())
            .filter_map(|l| l.strip_prefix("STATUS="))
            .map(str::to_string)
            .collect()
    }
}

/// What a Wayland compositor test needs where `nobody` may read it: cage
/// and sway refuse to run as root, so as root the tests run them (and the
/// player) as `nobody`, with a runtime directory of its own.
pub struct CompositorScratch {
    pub dir: std::path::PathBuf,
    /// `XDG_RUNTIME_DIR` for the compositor and its clients.
    pub runtime: std::path::PathBuf,
    /// A copy of the player binary.
    pub player: std::path::PathBuf,
    /// The demo pack.
    pub pack: std::path::PathBuf,
}

impl CompositorScratch {
    pub fn new(name: &str) -> CompositorScratch {
        let dir = std::env::temp_dir().join(format!("lianpu-{name}-{}", std::process::id()));
        let runtime = dir.join("runtime");
        std::fs::create_dir_all(&runtime).unwrap();
        let player = dir.join("lianpu-player");
        std::fs::copy(env!("CARGO_BIN_EXE_lianpu-player"), &player).unwrap();
        let pack = dir.join("demo.lpk");
        std::fs::write(&pack, demo_pack_bytes()).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
        std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
        if is_root() {
            let status = std::process::Command::new("chown")
                .args(["65534:65534"])
                .arg(&runtime)
                .status()
                .unwrap();
            assert!(status.success());
        }
        CompositorScratch {
            dir,
            runtime,
            player,
            pack,
        }
    }

    /// `program` run as the compositor's user, with a clean environment
    /// that points at the runtime directory.
    pub fn command(&self, program: &std::path::Path) -> std::process::Command {
        let mut c = if is_root() {
            let mut c = std::process::Command::new("setpriv");
            c.args(["--reuid=65534", "--regid=65534", "--clear-groups"])
                .arg(program);
            c
        } else {
            std::process::Command::new(program)
        };
        c.env_clear()
            .env("PATH", "/usr/bin:/bin")
            .env("XDG_RUNTIME_DIR", &self.runtime)
            .env("WLR_BACKENDS", "headless")
            .env("WLR_RENDERER", "pixman")
            .env("WLR_LIBINPUT_NO_DEVICES", "1");
        c
    }
}

impl Drop for CompositorScratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

pub fn is_root() -> bool {
    // SAFETY: getuid has no preconditions and cannot fail.
    unsafe { libc::getuid() == 0 }
}
