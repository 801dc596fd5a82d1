//! The technicians' commands on a real library: `import`, `packs`,
//! `rollback`; the player killed with SIGKILL at random points of an
//! import, a hundred times; and which pack `play` starts on when the
//! installed ones are damaged.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

use lianpu_content::packing::assemble;
use lianpu_content::signing::{keygen, SecretKey};
use lianpu_format::pack::Pack;
use lianpu_packs::Library;

struct Kiosk {
    dir: tempfile::TempDir,
    config: PathBuf,
    public: String,
    secret: SecretKey,
}

impl Kiosk {
    /// A kiosk config naming a library, the exhibit and a trusted key,
    /// all in a scratch directory; `builtin` as the built-in pack.
    fn new(builtin: Option<&Path>) -> Kiosk {
        Kiosk::with(builtin, "")
    }

    /// The same, with more lines for `[packs]`.
    fn with(builtin: Option<&Path>, packs: &str) -> Kiosk {
        let dir = tempfile::tempdir().unwrap();
        let (public, secret) = keygen(None).unwrap();
        let key = dir.path().join("museum.pub");
        std::fs::write(&key, &public).unwrap();
        let config = dir.path().join("kiosk.toml");
        std::fs::write(
            &config,
            format!(
                "[packs]\nexhibit = \"lianpu-demo\"\nlibrary = \"{}\"\nkeys = [\"{}\"]\nbuiltin = \"{}\"\n{}\n",
                dir.path().join("library").display(),
                key.display(),
                builtin.map_or(String::new(), |b| b.display().to_string()),
                packs.replace("DIR", &dir.path().display().to_string()),
            ),
        )
        .unwrap();
        Kiosk {
            dir,
            config,
            public,
            secret: SecretKey::from_text(&secret, None).unwrap(),
        }
    }

    fn library(&self) -> Library {
        Library::at(&self.dir.path().join("library"))
    }

    /// The demo pack as release `sequence`, signed with this kiosk's key.
    fn pack(&self, sequence: u64) -> PathBuf {
        let path = self.dir.path().join(format!("release-{sequence}.lpk"));
        std::fs::write(&path, release(sequence, Some(&self.secret))).unwrap();
        path
    }

    fn player(&self, args: &[&str]) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_lianpu-player"));
        c.args(args).arg("--config").arg(&self.config);
        c
    }

    fn run(&self, args: &[&str]) -> Output {
        let out = self.player(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
        out
    }

    /// The current pack's sequence, the pack read whole and verified.
    fn current_sequence(&self) -> Option<u64> {
        let path = self.library().current().unwrap()?;
        let bytes = std::fs::read(path).unwrap();
        let (pack, _) = Pack::open_signed(&bytes, &[self.public.as_str()]).unwrap();
        pack.validate_contents().unwrap();
        Some(pack.manifest.sequence)
    }
}

/// The demo key pair's secret half (committed, and so public).
/// The tests that run a player for long hold this, one at a time: the
/// import threads run at nice 19, so a show and a hundred killed imports
/// beside them on two cores would starve them for minutes.
static PLAYING: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn playing() -> std::sync::MutexGuard<'static, ()> {
    PLAYING.lock().unwrap_or_else(|e| e.into_inner())
}

fn demo_key() -> SecretKey {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../content/sources/keys/demo.key");
    SecretKey::from_text(&std::fs::read_to_string(path).unwrap(), None).unwrap()
}

fn release(sequence: u64, key: Option<&SecretKey>) -> Vec<u8> {
    let demo = Pack::open(common::demo_pack_bytes()).unwrap();
    let mut m = demo.manifest.clone();
    m.sequence = sequence;
    m.version = format!("2027.{sequence}");
    // In its colours: what these tests ask of a pack is where it lies and
    // whether it verifies, and each import would decode every painting's
    // mip levels again (the kill tests import hundreds of times).
    let mut paint = std::collections::HashSet::new();
    for c in &mut m.characters {
        paint.extend(c.paint_frames.take());
        for s in &mut c.schemes {
            paint.extend(s.paint.take());
        }
    }
    m.files.retain(|f| !paint.contains(&f.path));
    let files: Vec<(String, Vec<u8>)> = m
        .files
        .iter()
        .map(|f| (f.path.clone(), demo.file(&f.path).unwrap().to_vec()))
        .collect();
    assemble(&m, &files, key, 0).unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn import_packs_and_rollback() {
    let k = Kiosk::new(None);
    let (one, two) = (k.pack(1), k.pack(2));
    let o = k.run(&["import", one.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("installed"), "{}", text(&o));
    let o = k.run(&["import", two.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(k.current_sequence(), Some(2));

    let o = k.run(&["packs"]);
    let listing = text(&o);
    assert!(o.status.success(), "{listing}");
    let line = |role: &str| {
        listing
            .lines()
            .find(|l| l.starts_with(role))
            .unwrap_or_else(|| panic!("no {role} line in {listing}"))
            .to_string()
    };
    assert!(line("current").contains("sequence 2"), "{listing}");
    assert!(line("current").contains("signed by museum"), "{listing}");
    assert!(line("previous").contains("sequence 1"), "{listing}");

    // Older than what is installed: refused, exit 1, unless forced.
    let o = k.run(&["import", one.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("not newer"), "{}", text(&o));

    let o = k.run(&["rollback"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(k.current_sequence(), Some(1));
    let o = k.run(&["rollback"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(k.current_sequence(), Some(2));

    // The demo key is not trusted without --demo.
    let demo_signed = k.dir.path().join("demo-signed.lpk");
    let demo_key = demo_key();
    std::fs::write(&demo_signed, release(3, Some(&demo_key))).unwrap();
    let o = k.run(&["import", demo_signed.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert_eq!(k.current_sequence(), Some(2));
    let o = k.run(&["import", "--demo", demo_signed.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("DEMO key"), "{}", text(&o));
    // The demo key installed as if it were the museum's is still named.
    let o = k.run(&[
        "packs",
        "--trust",
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../content/sources/keys/demo.pub")
            .to_str()
            .unwrap(),
    ]);
    assert!(text(&o).contains("the DEMO key"), "{}", text(&o));
}

/// xorshift64*: the kill points, the same every run.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
}

#[test]
fn an_import_killed_at_any_point_loses_nothing() {
    let _one_at_a_time = playing();
    let k = Kiosk::new(None);
    let (one, two) = (k.pack(1), k.pack(2));
    assert!(k.run(&["import", one.to_str().unwrap()]).status.success());
    // How long a whole import takes here, to spread the kills over it.
    let t0 = Instant::now();
    assert!(k.run(&["import", two.to_str().unwrap()]).status.success());
    let whole = t0.elapsed();
    let lib = k.library();
    let lock = lib.lock().unwrap();
    lib.rollback(&lock).unwrap();
    drop(lock);

    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut old, mut new, mut finished) = (0, 0, 0);
    for _ in 0..100 {
        let mut child = k
            .player(&["import", two.to_str().unwrap()])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let at = whole.mul_f64((rng.next() % 1000) as f64 / 1000.0 * 1.6);
        std::thread::sleep(at);
        if child.try_wait().unwrap().is_some() {
            finished += 1;
        }
        let _ = child.kill();
        child.wait().unwrap();
        // Whatever the instant, the current pack is whole and verified.
        match k.current_sequence() {
            Some(1) => old += 1,
            Some(2) => {
                new += 1;
                let lock = lib.lock().unwrap();
                lib.rollback(&lock).unwrap();
            }
            s => panic!("current pack after a kill: {s:?}"),
        }
        assert!(k.run(&["packs"]).status.success());
    }
    println!(
        "100 imports killed (SIGKILL) at random points over {:.0} ms: old pack kept {old}, new pack installed {new} ({finished} had finished); never a partial or missing pack",
        whole.as_secs_f64() * 1000.0
    );
    assert!(
        old > 0 && new > 0,
        "the kills did not spread over the import"
    );
    // The next import clears what the killed ones left in staging.
    assert!(k.run(&["import", two.to_str().unwrap()]).status.success());
    assert_eq!(
        std::fs::read_dir(k.dir.path().join("library/staging"))
            .unwrap()
            .count(),
        0
    );
}

/// `play` starts on the current pack; a damaged current pack is said and
/// the previous one plays; with both damaged, the built-in pack plays.
#[test]
fn play_starts_on_what_verifies() {
    let demo_key = demo_key();
    let builtin_dir = tempfile::tempdir().unwrap();
    let builtin = builtin_dir.path().join("demo.lpk");
    std::fs::write(&builtin, release(7, Some(&demo_key))).unwrap();
    let k = Kiosk::new(Some(&builtin));
    let play = |k: &Kiosk| {
        let o = k.run(&[
            "play",
            "--headless",
            "--frames",
            "3",
            "--size",
            "32x18",
            "--no-sound",
        ]);
        (o.status.success(), text(&o))
    };
    // Nothing installed: the built-in pack.
    let (ok, out) = play(&k);
    assert!(ok, "{out}");
    assert!(out.contains("built-in pack lianpu-demo 2027.7"), "{out}");

    for s in [1, 2] {
        assert!(k
            .run(&["import", k.pack(s).to_str().unwrap()])
            .status
            .success());
    }
    let (ok, out) = play(&k);
    assert!(
        ok && out.contains("current pack lianpu-demo 2027.2"),
        "{out}"
    );

    let damage = |p: &Path| {
        let mut b = std::fs::read(p).unwrap();
        let n = b.len();
        b[n / 2] ^= 0x20;
        // Installed packs are never changed in place: a new inode.
        std::fs::remove_file(p).unwrap();
        std::fs::write(p, b).unwrap();
    };
    damage(&k.library().current().unwrap().unwrap());
    let (ok, out) = play(&k);
    assert!(ok, "{out}");
    assert!(out.contains("the current pack does not verify"), "{out}");
    assert!(out.contains("previous pack lianpu-demo 2027.1"), "{out}");

    damage(&k.library().previous().unwrap().unwrap());
    let (ok, out) = play(&k);
    assert!(ok, "{out}");
    assert!(out.contains("the previous pack does not verify"), "{out}");
    assert!(out.contains("built-in pack"), "{out}");
}

/// A newer pack in the import directory while the exhibit plays: the show
/// goes on, then switches to it at the end of a clip.
#[test]
fn a_pack_imported_while_playing_starts_after_a_clip() {
    let _one_at_a_time = playing();
    let k = Kiosk::with(None, "import = \"DIR/stick\"");
    std::fs::create_dir(k.dir.path().join("stick")).unwrap();
    assert!(k
        .run(&["import", k.pack(1).to_str().unwrap()])
        .status
        .success());
    std::fs::copy(k.pack(2), k.dir.path().join("stick/release-2.lpk")).unwrap();
    let o = k.run(&[
        "play",
        "--headless",
        "--frames",
        "1500",
        "--size",
        "32x18",
        "--no-sound",
    ]);
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    assert!(out.contains("current pack lianpu-demo 2027.1"), "{out}");
    assert!(out.contains("1 pack switches"), "{out}");
    assert_eq!(k.current_sequence(), Some(2));
    let report =
        std::fs::read_to_string(k.dir.path().join("stick/lianpu-import-report.txt")).unwrap();
    assert!(report.contains("installed"), "{report}");
}

/// Nothing installed verifies and there is no built-in pack: the player
/// does not exit (into a restart loop with nothing on screen); it waits
/// for a pack in the import directory, then plays it.
#[test]
fn with_nothing_to_play_the_player_waits_for_a_pack() {
    let _one_at_a_time = playing();
    let k = Kiosk::with(None, "import = \"DIR/stick\"");
    let stick = k.dir.path().join("stick");
    std::fs::create_dir(&stick).unwrap();
    let log = k.dir.path().join("play.log");
    let mut child = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 640x480x24"])
        .arg(env!("CARGO_BIN_EXE_lianpu-player"))
        .args([
            "play",
            "--windowed",
            "160x120",
            "--frames",
            "20",
            "--no-hid",
            "--no-sound",
            "--panel",
            "/nonexistent",
            "--config",
        ])
        .arg(&k.config)
        .stdout(std::fs::File::create(&log).unwrap())
        .stderr(std::fs::File::create(log.with_extension("err")).unwrap())
        .spawn()
        .unwrap();
    let output = || {
        format!(
            "{}{}",
            std::fs::read_to_string(&log).unwrap_or_default(),
            std::fs::read_to_string(log.with_extension("err")).unwrap_or_default()
        )
    };
    std::thread::sleep(std::time::Duration::from_secs(4));
    assert!(
        child.try_wait().unwrap().is_none(),
        "it exited: {}",
        output()
    );
    std::fs::copy(k.pack(1), stick.join("first.lpk")).unwrap();
    let end = Instant::now() + std::time::Duration::from_secs(120);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > end {
            let _ = child.kill();
            panic!("still waiting after the pack arrived: {}", output());
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    };
    let out = output();
    assert!(status.success(), "{out}");
    assert!(out.contains("no pack to play"), "{out}");
    assert!(out.contains("imported while waiting for content"), "{out}");
    assert_eq!(k.current_sequence(), Some(1));
}

/// A technician's `rollback` and `import` from a shell, while the exhibit
/// plays: the running show takes each new current pack up after a clip,
/// with no restart.
#[test]
fn a_rollback_or_import_from_a_shell_reaches_the_running_show() {
    let _one_at_a_time = playing();
    let k = Kiosk::new(None);
    for s in [1, 2] {
        assert!(k
            .run(&["import", k.pack(s).to_str().unwrap()])
            .status
            .success());
    }
    let log = k.dir.path().join("play.log");
    let mut child = k
        .player(&[
            "play",
            "--headless",
            "--frames",
            "1000000",
            "--size",
            "32x18",
            "--no-sound",
        ])
        .env("LIANPU_LOG", "warn,lianpu_player=info")
        .stdout(std::fs::File::create(&log).unwrap())
        .stderr(std::fs::File::create(log.with_extension("err")).unwrap())
        .spawn()
        .unwrap();
    let output = || {
        format!(
            "{}{}",
            std::fs::read_to_string(&log).unwrap_or_default(),
            std::fs::read_to_string(log.with_extension("err")).unwrap_or_default()
        )
    };
    // Generous: the import threads run at nice 19 beside a show that
    // draws frames back to back.
    let wait_for = |needle: &str, child: &mut std::process::Child| {
        let end = Instant::now() + std::time::Duration::from_secs(300);
        while !output().contains(needle) {
            let exited = child.try_wait().unwrap();
            if exited.is_some() || Instant::now() > end {
                let _ = child.kill();
                // How it ended: once (in a full run, not reproduced alone)
                // the player stopped here with nothing on stderr.
                panic!("never said {needle:?} (player {exited:?}): {}", output());
            }
            std::thread::sleep(std::time::Duration::from_millis(200));
        }
    };
    wait_for("current pack lianpu-demo 2027.2", &mut child);

    let o = k.run(&["rollback"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("a running player switches to it"),
        "{}",
        text(&o)
    );
    wait_for("now playing lianpu-demo 2027.1 (sequence 1)", &mut child);

    let o = k.run(&["import", k.pack(3).to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    wait_for("now playing lianpu-demo 2027.3 (sequence 3)", &mut child);
    let _ = child.kill();
    let _ = child.wait();
    let out = output();
    assert!(
        out.contains("the current pack is now lianpu-demo 2027.1 (sequence 1"),
        "{out}"
    );
    // Each change is taken up once.
    assert_eq!(out.matches("now playing lianpu-demo").count(), 2, "{out}");
    assert_eq!(k.current_sequence(), Some(3));
}

/// The syscalls by which an import or a rollback changes the disk; a kill
/// before any of them is a kill between two steps.
const CHANGING_SYSCALLS: [&str; 13] = [
    "write",
    "pwrite64",
    "fsync",
    "fdatasync",
    "rename",
    "renameat",
    "renameat2",
    "unlink",
    "unlinkat",
    "symlink",
    "symlinkat",
    "mkdir",
    "ftruncate",
];

/// The library's (current, previous) packs by sequence.
type Roles = (Option<u64>, Option<u64>);

/// The library's roles, each pack read whole and verified.
fn roles(k: &Kiosk) -> Roles {
    roles_at(k, k.library().root()).unwrap_or_else(|e| panic!("{e}"))
}

/// Copies directory `from` to `to` (made anew), files and links alike.
fn copy_tree(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    let status = Command::new("cp")
        .arg("-a")
        .arg(from)
        .arg(to)
        .status()
        .unwrap();
    assert!(status.success());
}

/// The player with `args` (and this kiosk's config) under strace with
/// `strace_args`, quiet, run to its end.
fn under_strace(k: &Kiosk, strace_args: &[String], args: &[&str]) -> std::process::ExitStatus {
    Command::new("strace")
        .args(["-f", "-qq"])
        .args(strace_args)
        .arg(env!("CARGO_BIN_EXE_lianpu-player"))
        .args(args)
        .arg("--config")
        .arg(&k.config)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .expect("strace runs (tests/run.sh installs it)")
}

/// Runs the player with `args` under strace, killed (SIGKILL) at the
/// `n`th call of `syscall`; whether the kill came before it finished.
fn killed_at(k: &Kiosk, syscall: &str, n: usize, args: &[&str]) -> bool {
    use std::os::unix::process::ExitStatusExt;
    let strace = [
        "-o".into(),
        "/dev/null".into(),
        "-e".into(),
        format!("trace={syscall}"),
        "-e".into(),
        format!("inject={syscall}:signal=KILL:when={n}"),
    ];
    let status = under_strace(k, &strace, args);
    let killed = status.signal() == Some(9) || status.code() == Some(128 + 9);
    assert!(
        killed || status.success(),
        "{args:?} under strace: {status}"
    );
    killed
}

/// Every kill point of `args` (each call of each syscall that changes the
/// disk) from the library as `before` holds it: after each kill the
/// library is one of `allowed` (current, previous), both packs there and
/// verifying. Returns the kill points tried and the states seen.
fn kill_everywhere(
    k: &Kiosk,
    before: &Path,
    args: &[&str],
    allowed: [Roles; 2],
) -> (usize, Vec<Roles>) {
    let library = k.dir.path().join("library");
    let mut points = 0;
    let mut seen = Vec::new();
    for syscall in CHANGING_SYSCALLS {
        copy_tree(before, &library);
        let calls = calls_of(k, syscall, args);
        // Every call, except the pack's many writes into staging (every
        // one of them is before anything named changes): there the first
        // ten, one in every twentieth, and the last fifteen.
        let step = (calls / 20).max(1);
        let chosen =
            (1..=calls + 1).filter(|&n| calls <= 40 || n <= 10 || n % step == 0 || n + 15 > calls);
        for n in chosen {
            copy_tree(before, &library);
            let killed = killed_at(k, syscall, n, args);
            let state = roles(k);
            assert!(
                allowed.contains(&state),
                "{args:?} killed at call {n} of {calls} of {syscall}: (current, previous) = {state:?}, not one of {allowed:?}"
            );
            if !seen.contains(&state) {
                seen.push(state);
            }
            assert_eq!(killed, n <= calls, "call {n} of {calls} of {syscall}");
            points += killed as usize;
        }
    }
    (points, seen)
}

/// How many times the player with `args` calls `syscall`, run to the end
/// under strace.
fn calls_of(k: &Kiosk, syscall: &str, args: &[&str]) -> usize {
    let log = k.dir.path().join("strace.log");
    let strace = [
        "-e".into(),
        format!("trace={syscall}"),
        "-o".into(),
        log.display().to_string(),
    ];
    let status = under_strace(k, &strace, args);
    assert!(status.success(), "{args:?} under strace: {status}");
    let text = std::fs::read_to_string(&log).unwrap();
    // Lines are `PID NAME(...` (or `NAME(...` with one process).
    let call = format!("{syscall}(");
    text.lines()
        .filter(|l| l.starts_with(&call) || l.contains(&format!(" {call}")))
        .count()
}

#[test]
fn a_kill_at_every_syscall_of_an_import_or_a_rollback_keeps_both_packs() {
    // Two links re-pointed one after the other lost the rollback pack: a
    // kill between the renames left both on the old current, and the next
    // writer removed the pack neither named.
    let _one_at_a_time = playing();
    let k = Kiosk::new(None);
    let (one, two, three) = (k.pack(1), k.pack(2), k.pack(3));
    for p in [&one, &two] {
        assert!(k.run(&["import", p.to_str().unwrap()]).status.success());
    }
    assert_eq!(roles(&k), (Some(2), Some(1)));
    let before_import = k.dir.path().join("before-import");
    copy_tree(&k.dir.path().join("library"), &before_import);
    let (import_points, seen) = kill_everywhere(
        &k,
        &before_import,
        &["import", three.to_str().unwrap()],
        [(Some(2), Some(1)), (Some(3), Some(2))],
    );
    assert_eq!(
        seen.len(),
        2,
        "the kills did not reach both sides: {seen:?}"
    );
    // The rollback from (3, 2).
    assert!(k.run(&["import", three.to_str().unwrap()]).status.success());
    assert_eq!(roles(&k), (Some(3), Some(2)));
    let before_rollback = k.dir.path().join("before-rollback");
    copy_tree(&k.dir.path().join("library"), &before_rollback);
    let (rollback_points, seen) = kill_everywhere(
        &k,
        &before_rollback,
        &["rollback"],
        [(Some(3), Some(2)), (Some(2), Some(3))],
    );
    assert_eq!(
        seen.len(),
        2,
        "the kills did not reach both sides: {seen:?}"
    );
    println!(
        "killed an import at {import_points} points and a rollback at {rollback_points} (each call of each syscall that changes the disk, the pack's writes into staging sampled): every library after was the one before or the one after, both packs verifying"
    );
    // The next writer clears what the kills left, and keeps both packs.
    assert!(k.run(&["import", three.to_str().unwrap()]).status.success());
    assert_eq!(roles(&k), (Some(3), Some(2)));
}

#[test]
fn a_damaged_current_pack_lets_no_older_pack_in() {
    let k = Kiosk::new(None);
    let (one, two) = (k.pack(1), k.pack(2));
    for p in [&one, &two] {
        assert!(k.run(&["import", p.to_str().unwrap()]).status.success());
    }
    // The current pack's file is damaged on the kiosk's disk.
    let current = k.library().current().unwrap().unwrap();
    let mut bytes = std::fs::read(&current).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle..middle + 64]
        .iter_mut()
        .for_each(|b| *b ^= 0xa5);
    bytes[..600].iter_mut().for_each(|b| *b ^= 0x5a);
    std::fs::write(&current, &bytes).unwrap();
    let o = k.run(&["import", one.to_str().unwrap()]);
    let said = text(&o);
    assert!(
        !o.status.success(),
        "an older pack installed over a damaged one: {said}"
    );
    assert!(
        said.contains("not newer")
            && said.contains("sequence 2")
            && said.contains("no longer verifies"),
        "{said}"
    );
    // Staff may still force it; the damaged pack does not become the one
    // a rollback returns to (here the forced pack was the previous one,
    // so there is none).
    let o = k.run(&["import", one.to_str().unwrap(), "--force"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(roles(&k), (Some(1), None));
    // Over a damaged current pack, the previous one stays the rollback.
    let three = k.pack(3);
    assert!(k.run(&["import", three.to_str().unwrap()]).status.success());
    let current = k.library().current().unwrap().unwrap();
    std::fs::write(&current, b"damaged").unwrap();
    let four = k.pack(4);
    assert!(k.run(&["import", four.to_str().unwrap()]).status.success());
    assert_eq!(roles(&k), (Some(4), Some(1)));
}

#[test]
fn the_technicians_commands_end_quietly_on_a_closed_pipe() {
    use std::os::unix::process::ExitStatusExt;
    let k = Kiosk::new(None);
    let one = k.pack(1);
    assert!(k.run(&["import", one.to_str().unwrap()]).status.success());
    let mut child = k
        .player(&["packs"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The reader (`| head`) goes before the command has written.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !err.contains("panicked") && !err.contains("Broken pipe"),
        "packs: {err}"
    );
    assert!(
        out.status.success() || out.status.signal() == Some(13),
        "packs: {}",
        out.status
    );
}

/// A power cut, modelled on a syscall trace: what an import or rollback
/// did to the library (strace's record of the real binary), replayed into
/// a model of the disk that keeps only what was made durable, as POSIX
/// promises no more: a file's bytes once it is fsynced, a directory's
/// entries (files made, renamed, removed) once the directory is.
mod power {
    use std::collections::BTreeMap;
    use std::path::{Path, PathBuf};

    #[derive(Clone, Debug, PartialEq)]
    enum Node {
        File(usize),
        Dir,
        Link(String),
    }

    #[derive(Clone, Debug)]
    struct Inode {
        /// Where the library before held it (its bytes come from there).
        before: Option<PathBuf>,
        written: u64,
        durable: u64,
    }

    /// One step of the trace, its paths relative to the library.
    #[derive(Clone, Debug)]
    pub enum Op {
        Create { path: PathBuf, truncate: bool },
        Write { path: PathBuf, bytes: u64 },
        Sync { path: PathBuf },
        Rename { from: PathBuf, to: PathBuf },
        Unlink { path: PathBuf },
        Mkdir { path: PathBuf },
        Symlink { target: String, path: PathBuf },
    }

    fn quoted(args: &str) -> Vec<String> {
        args.split('"')
            .enumerate()
            .filter(|(i, _)| i % 2 == 1)
            .map(|(_, s)| s.to_string())
            .collect()
    }

    /// The path an fd argument or result (`3</a/b>`) names.
    fn fd_path(s: &str) -> Option<String> {
        let start = s.find('<')? + 1;
        let end = s[start..].find('>')? + start;
        Some(s[start..end].to_string())
    }

    /// The trace's steps (`strace -f -y -s 0`) under `root`.
    pub fn parse(log: &str, root: &Path) -> Vec<Op> {
        let rel = |p: &str| Path::new(p).strip_prefix(root).ok().map(Path::to_path_buf);
        let mut ops = Vec::new();
        for line in log.lines() {
            let line = line
                .trim_start_matches(|c: char| c.is_ascii_digit())
                .trim_start();
            let (Some(open), Some(eq)) = (line.find('('), line.rfind(") = ")) else {
                continue;
            };
            let (name, args, ret) = (&line[..open], &line[open + 1..eq], &line[eq + 4..]);
            if ret.starts_with('-') {
                continue;
            }
            let q = quoted(args);
            let op = match name {
                "openat" if args.contains("O_CREAT") => {
                    fd_path(ret).and_then(|p| rel(&p)).map(|path| Op::Create {
                        path,
                        truncate: args.contains("O_TRUNC"),
                    })
                }
                "write" | "pwrite64" => fd_path(args).and_then(|p| rel(&p)).map(|path| Op::Write {
                    path,
                    bytes: ret.split_whitespace().next().unwrap().parse().unwrap(),
                }),
                "fsync" | "fdatasync" => fd_path(args)
                    .and_then(|p| rel(&p))
                    .map(|path| Op::Sync { path }),
                "rename" | "renameat" | "renameat2" if q.len() == 2 => {
                    match (rel(&q[0]), rel(&q[1])) {
                        (Some(from), Some(to)) => Some(Op::Rename { from, to }),
                        _ => None,
                    }
                }
                "unlink" | "unlinkat" if q.len() == 1 => rel(&q[0]).map(|path| Op::Unlink { path }),
                "mkdir" | "mkdirat" if q.len() == 1 => rel(&q[0]).map(|path| Op::Mkdir { path }),
                "symlink" | "symlinkat" if q.len() == 2 => rel(&q[1]).map(|path| Op::Symlink {
                    target: q[0].clone(),
                    path,
                }),
                _ => None,
            };
            ops.extend(op);
        }
        ops
    }

    fn parent(p: &Path) -> PathBuf {
        p.parent().map(Path::to_path_buf).unwrap_or_default()
    }

    pub struct Disk {
        inodes: Vec<Inode>,
        now: BTreeMap<PathBuf, Node>,
        durable: BTreeMap<PathBuf, Node>,
    }

    impl Disk {
        /// The library as `before` holds it, all of it durable.
        pub fn of(before: &Path) -> Disk {
            let mut disk = Disk {
                inodes: Vec::new(),
                now: BTreeMap::new(),
                durable: BTreeMap::new(),
            };
            let mut stack = vec![PathBuf::new()];
            while let Some(dir) = stack.pop() {
                for e in std::fs::read_dir(before.join(&dir)).unwrap() {
                    let e = e.unwrap();
                    let rel = dir.join(e.file_name());
                    let kind = e.file_type().unwrap();
                    let node = if kind.is_symlink() {
                        Node::Link(std::fs::read_link(e.path()).unwrap().display().to_string())
                    } else if kind.is_dir() {
                        stack.push(rel.clone());
                        Node::Dir
                    } else {
                        let len = e.metadata().unwrap().len();
                        disk.inodes.push(Inode {
                            before: Some(rel.clone()),
                            written: len,
                            durable: len,
                        });
                        Node::File(disk.inodes.len() - 1)
                    };
                    disk.now.insert(rel, node);
                }
            }
            disk.durable = disk.now.clone();
            disk
        }

        pub fn apply(&mut self, op: &Op) {
            match op {
                Op::Create { path, truncate } => {
                    if *truncate || !self.now.contains_key(path) {
                        self.inodes.push(Inode {
                            before: None,
                            written: 0,
                            durable: 0,
                        });
                        self.now
                            .insert(path.clone(), Node::File(self.inodes.len() - 1));
                    }
                }
                Op::Write { path, bytes } => {
                    if let Some(Node::File(i)) = self.now.get(path) {
                        self.inodes[*i].written += bytes;
                    }
                }
                Op::Sync { path } => match self.now.get(path) {
                    Some(Node::File(i)) => self.inodes[*i].durable = self.inodes[*i].written,
                    Some(Node::Dir) | None
                        if path.as_os_str().is_empty()
                            || self.now.get(path) == Some(&Node::Dir) =>
                    {
                        self.durable.retain(|p, _| parent(p) != *path);
                        for (p, n) in &self.now {
                            if parent(p) == *path {
                                self.durable.insert(p.clone(), n.clone());
                            }
                        }
                    }
                    _ => {}
                },
                Op::Rename { from, to } => {
                    if let Some(n) = self.now.remove(from) {
                        self.now.insert(to.clone(), n);
                    }
                }
                Op::Unlink { path } => {
                    self.now.remove(path);
                }
                Op::Mkdir { path } => {
                    self.now.insert(path.clone(), Node::Dir);
                }
                Op::Symlink { target, path } => {
                    self.now.insert(path.clone(), Node::Link(target.clone()));
                }
            }
        }

        /// Writes what survives a power cut now into `out`: the durable
        /// names, each file its durable bytes (from `before` for what was
        /// there, else from `after`, where the finished run left it).
        pub fn cut(&self, before: &Path, after: &Path, finished: &Disk, out: &Path) {
            let _ = std::fs::remove_dir_all(out);
            std::fs::create_dir_all(out).unwrap();
            for (p, node) in &self.durable {
                let at = out.join(p);
                std::fs::create_dir_all(at.parent().unwrap()).unwrap();
                match node {
                    Node::Dir => std::fs::create_dir_all(&at).unwrap(),
                    Node::Link(t) => std::os::unix::fs::symlink(t, &at).unwrap(),
                    Node::File(i) => {
                        let inode = &self.inodes[*i];
                        let source = match &inode.before {
                            Some(b) => Some(before.join(b)),
                            None => finished
                                .now
                                .iter()
                                .find(|(_, n)| **n == Node::File(*i))
                                .map(|(q, _)| after.join(q)),
                        };
                        let mut bytes = source
                            .and_then(|s| std::fs::read(s).ok())
                            .unwrap_or_default();
                        bytes.resize(inode.durable as usize, 0);
                        std::fs::write(&at, bytes).unwrap();
                    }
                }
            }
        }
    }
}

/// The library at `root`'s (current, previous), each pack read whole and
/// verified, or what is wrong.
fn roles_at(k: &Kiosk, root: &Path) -> Result<Roles, String> {
    let lib = Library::at(root);
    let verified = |path: Option<PathBuf>| -> Result<Option<u64>, String> {
        let Some(path) = path else { return Ok(None) };
        let bytes = std::fs::read(&path)
            .map_err(|e| format!("{} is named but gone: {e}", path.display()))?;
        let (pack, _) = Pack::open_signed(&bytes, &[k.public.as_str()])
            .map_err(|e| format!("{} does not verify: {e}", path.display()))?;
        pack.validate_contents().map_err(|e| e.to_string())?;
        Ok(Some(pack.manifest.sequence))
    };
    Ok((
        verified(lib.current().map_err(|e| e.to_string())?)?,
        verified(lib.previous().map_err(|e| e.to_string())?)?,
    ))
}

/// `args` run under strace from the library `before`, then a power cut
/// after each sync of the trace: each leaves one of `allowed`, and the
/// finished run's durable state is the last of them. Returns the cuts.
fn cut_everywhere(k: &Kiosk, before: &Path, args: &[&str], allowed: [Roles; 2]) -> usize {
    let library = k.dir.path().join("library");
    copy_tree(before, &library);
    let log = k.dir.path().join("power.log");
    let traced = "trace=openat,write,pwrite64,fsync,fdatasync,rename,renameat,renameat2,unlink,unlinkat,mkdir,mkdirat,symlink,symlinkat";
    let strace = ["-y", "-s", "0", "-e", traced, "-o"]
        .map(String::from)
        .into_iter()
        .chain([log.display().to_string()])
        .collect::<Vec<_>>();
    let status = under_strace(k, &strace, args);
    assert!(status.success(), "{args:?} under strace: {status}");
    let root = std::fs::canonicalize(&library).unwrap();
    let ops = power::parse(&std::fs::read_to_string(&log).unwrap(), &root);
    assert!(
        ops.len() > 3,
        "the trace holds {} steps: {ops:?}",
        ops.len()
    );
    let mut finished = power::Disk::of(before);
    for op in &ops {
        finished.apply(op);
    }
    let mut disk = power::Disk::of(before);
    let out = k.dir.path().join("after-the-cut");
    let mut cuts = 0;
    let mut last = None;
    for (i, op) in ops.iter().enumerate() {
        disk.apply(op);
        if !matches!(op, power::Op::Sync { .. }) && i + 1 != ops.len() {
            continue;
        }
        disk.cut(before, &library, &finished, &out);
        let state = roles_at(k, &out);
        assert!(
            state.as_ref().is_ok_and(|s| allowed.contains(s)),
            "{args:?}, power cut after step {i} ({op:?}): {state:?}, not one of {allowed:?}"
        );
        last = state.ok();
        cuts += 1;
    }
    assert_eq!(
        last,
        Some(allowed[1]),
        "{args:?}: done, but a power cut then loses it"
    );
    cuts
}

#[test]
fn a_power_cut_at_any_sync_of_an_import_or_a_rollback_keeps_both_packs() {
    let _one_at_a_time = playing();
    let k = Kiosk::new(None);
    let (one, two, three) = (k.pack(1), k.pack(2), k.pack(3));
    for p in [&one, &two] {
        assert!(k.run(&["import", p.to_str().unwrap()]).status.success());
    }
    let before_import = k.dir.path().join("before-import");
    copy_tree(&k.dir.path().join("library"), &before_import);
    let import_cuts = cut_everywhere(
        &k,
        &before_import,
        &["import", three.to_str().unwrap()],
        [(Some(2), Some(1)), (Some(3), Some(2))],
    );
    let before_rollback = k.dir.path().join("before-rollback");
    copy_tree(&k.dir.path().join("library"), &before_rollback);
    let rollback_cuts = cut_everywhere(
        &k,
        &before_rollback,
        &["rollback"],
        [(Some(3), Some(2)), (Some(2), Some(3))],
    );
    println!("power cut after each of {import_cuts} syncs of an import and {rollback_cuts} of a rollback: every library was the one before or after, and each finished one survived");
}
