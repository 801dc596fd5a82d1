//! Real signed packs for the import tests: the demo pack (built from the
//! real sources at the tests' sample count) renamed, resequenced and
//! signed with keys made here.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use lianpu_content::packing::assemble;
use lianpu_content::signing::{keygen, SecretKey};
use lianpu_format::pack::Pack;
use lianpu_packs::{Library, Policy, TrustedKey};

pub const EXHIBIT: &str = "lianpu-demo";

pub struct Signer {
    pub public: String,
    pub secret: SecretKey,
}

pub fn signer() -> Signer {
    let (public, secret) = keygen(None).expect("a key pair");
    Signer {
        public,
        secret: SecretKey::from_text(&secret, None).expect("its own secret key reads"),
    }
}

/// The demo pack as `name`, release `sequence`, signed by `key` (or not).
pub fn pack(name: &str, sequence: u64, key: Option<&SecretKey>) -> Vec<u8> {
    pack_made(name, sequence, None, key)
}

/// As `pack`, saying it was made at `created` (another build of the same
/// release) where given.
pub fn pack_made(
    name: &str,
    sequence: u64,
    created: Option<&str>,
    key: Option<&SecretKey>,
) -> Vec<u8> {
    let demo =
        Pack::open(lianpu_content::build::demo_pack_for_tests()).expect("the demo pack opens");
    let mut m = demo.manifest.clone();
    m.name = name.to_string();
    m.sequence = sequence;
    m.version = format!("1.{sequence}");
    if let Some(c) = created {
        m.created = c.to_string();
    }
    let files: Vec<(String, Vec<u8>)> = m
        .files
        .iter()
        .map(|f| (f.path.clone(), demo.file(&f.path).expect("listed").to_vec()))
        .collect();
    assemble(&m, &files, key, 0).expect("the pack assembles")
}

pub fn policy(s: &Signer) -> Policy {
    Policy {
        exhibit: Some(EXHIBIT.into()),
        keys: vec![TrustedKey {
            name: "museum".into(),
            text: s.public.clone(),
        }],
    }
}

pub fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write a pack");
    p
}

/// The sequence the library's current pack carries, read back whole
/// and verified as the player would.
pub fn current_sequence(lib: &Library, policy: &Policy) -> Option<u64> {
    let path = lib.current().expect("links readable")?;
    let bytes = std::fs::read(&path).expect("the current pack reads");
    let keys: Vec<&str> = policy.keys.iter().map(|k| k.text.as_str()).collect();
    let (pack, _) = Pack::open_signed(&bytes, &keys).expect("the current pack verifies");
    pack.validate_contents()
        .expect("the current pack's contents check");
    Some(pack.manifest.sequence)
}

pub fn staging_is_empty(lib: &Library) -> bool {
    std::fs::read_dir(lib.root().join("staging"))
        .map(|d| d.count() == 0)
        .unwrap_or(true)
}

/// Whether this process may loop-mount filesystems (root, with mount and
/// mkfs.ext4 present); the tests that need it say so when it may not.
pub fn can_mount() -> bool {
    let root = rustix_like_uid() == 0;
    let tools = ["mount", "umount", "mkfs.ext4"].iter().all(|t| {
        std::process::Command::new("sh")
            .args(["-c", &format!("command -v {t}")])
            .output()
            .is_ok_and(|o| o.status.success())
    });
    root && tools
}

fn rustix_like_uid() -> u32 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|u| u.parse().ok())
        })
        .unwrap_or(u32::MAX)
}

/// An ext4 image of `mb` megabytes loop-mounted at `dir`; unmounted
/// (lazily) when dropped.
pub struct Mounted {
    pub dir: PathBuf,
    mounted: bool,
}

impl Mounted {
    pub fn new(image: &Path, dir: &Path, mb: u64) -> Mounted {
        let f = std::fs::File::create(image).expect("image");
        f.set_len(mb << 20).expect("image size");
        run(
            "mkfs.ext4",
            &["-q", "-F", "-m", "0", image.to_str().unwrap()],
        );
        std::fs::create_dir_all(dir).expect("mount point");
        run(
            "mount",
            &["-o", "loop", image.to_str().unwrap(), dir.to_str().unwrap()],
        );
        Mounted {
            dir: dir.to_path_buf(),
            mounted: true,
        }
    }

    pub fn pull(&mut self) {
        if self.mounted {
            run("umount", &["-l", self.dir.to_str().unwrap()]);
            self.mounted = false;
        }
    }
}

impl Drop for Mounted {
    fn drop(&mut self) {
        if self.mounted {
            let _ = std::process::Command::new("umount")
                .args(["-l", self.dir.to_str().unwrap()])
                .status();
        }
    }
}

pub fn run(program: &str, args: &[&str]) {
    let out = std::process::Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{program}: {e}"));
    assert!(
        out.status.success(),
        "{program} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The filesystems most sticks staff carry have, which this kernel has no
/// driver for: read through FUSE (Debian's fusefat and exfat-fuse).
#[derive(Clone, Copy, Debug)]
pub enum StickFs {
    Vfat,
    Exfat,
}

/// A `fs` image of `mb` megabytes mounted through FUSE at `dir`;
/// unmounted (lazily, as a pulled stick goes) when pulled or dropped.
pub struct FuseStick {
    pub dir: PathBuf,
    mounted: bool,
    loop_device: Option<String>,
}

impl FuseStick {
    /// Whether this process can make and mount such sticks (root, the
    /// tools, /dev/fuse); the tests that need it say so when it cannot.
    pub fn possible() -> bool {
        let tools = [
            "mkfs.vfat",
            "mkfs.exfat",
            "fusefat",
            "mount.exfat-fuse",
            "losetup",
        ];
        rustix_like_uid() == 0
            && Path::new("/dev/fuse").exists()
            && tools.iter().all(|t| {
                std::process::Command::new("sh")
                    .args(["-c", &format!("command -v {t}")])
                    .output()
                    .is_ok_and(|o| o.status.success())
            })
    }

    pub fn new(fs: StickFs, image: &Path, dir: &Path, mb: u64) -> FuseStick {
        let f = std::fs::File::create(image).expect("image");
        f.set_len(mb << 20).expect("image size");
        std::fs::create_dir_all(dir).expect("mount point");
        let (image, dir_s) = (image.to_str().unwrap(), dir.to_str().unwrap());
        let loop_device = match fs {
            StickFs::Vfat => {
                run("mkfs.vfat", &["-F", "32", "-n", "STICK", image]);
                run("fusefat", &["-o", "rw+", image, dir_s]);
                None
            }
            StickFs::Exfat => {
                run("mkfs.exfat", &["-L", "STICK", image]);
                // exfat-fuse wants a block device.
                let out = std::process::Command::new("losetup")
                    .args(["-f", "--show", image])
                    .output()
                    .expect("losetup");
                assert!(out.status.success(), "losetup: {out:?}");
                let dev = String::from_utf8(out.stdout).unwrap().trim().to_string();
                run("mount.exfat-fuse", &[&dev, dir_s]);
                Some(dev)
            }
        };
        FuseStick {
            dir: dir.to_path_buf(),
            mounted: true,
            loop_device,
        }
    }

    /// The stick goes: its FUSE daemon is killed (open files then fail,
    /// as a removed device's do; a lazy unmount alone would keep serving
    /// them), and the mount is taken down.
    pub fn pull(&mut self) {
        if self.mounted {
            let dir = self.dir.to_str().unwrap();
            let _ = std::process::Command::new("pkill")
                .args(["-KILL", "-f", &format!("(fusefat|exfat).* {dir}( |$)")])
                .status();
            run("umount", &["-l", dir]);
            self.mounted = false;
        }
    }
}

impl Drop for FuseStick {
    fn drop(&mut self) {
        if self.mounted {
            let _ = std::process::Command::new("umount")
                .args(["-l", self.dir.to_str().unwrap()])
                .status();
        }
        if let Some(dev) = &self.loop_device {
            let _ = std::process::Command::new("losetup")
                .args(["-d", dev])
                .status();
        }
    }
}
