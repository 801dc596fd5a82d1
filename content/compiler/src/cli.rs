//! The compiler's command line: each command's arguments and what it
//! does with the library (build, inspect, verify, keygen, sign, preview,
//! export-ply); the binary parses `Cli` and calls [`run`]. Errors here are
//! `anyhow`, the edge where the library's typed errors meet a person.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use lianpu_format::pack::{Pack, MANIFEST};

use crate::character::Options;
use crate::progress::Progress;
use crate::signing::{self, SecretKey};
use crate::{build, inspect, packing, ply, preview};

#[derive(Parser)]
#[command(
    name = "lianpu-content",
    version,
    about = "Compile face rigs and exhibit sources into signed Lianpu content packs"
)]
pub struct Cli {
    /// Print machine-readable JSON instead of text.
    #[arg(long, global = true)]
    pub json: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Compile a pack source (pack.toml or its folder) into a pack.
    Build(BuildArgs),
    /// Summarise a pack: characters, schemes, poses, clips, counts.
    Inspect(InspectArgs),
    /// Check a pack's container, digests, contents and signature.
    Verify(VerifyArgs),
    /// Make a minisign key pair.
    Keygen(KeygenArgs),
    /// Sign (or re-sign) a pack, with a secret key or with a signature made
    /// by the standard minisign tool over the pack's manifest.json.
    Sign(SignArgs),
    /// Draw one character from the front on the CPU, to a PNG.
    Preview(PreviewArgs),
    /// Write one character's posed samples as a 3D Gaussian Splatting PLY
    /// (for SuperSplat and other splat viewers).
    ExportPly(ExportPlyArgs),
}

#[derive(clap::Args)]
pub struct BuildArgs {
    sources: PathBuf,
    #[arg(short, long)]
    output: PathBuf,
    /// minisign secret key to sign the pack with.
    #[arg(long)]
    key: Option<PathBuf>,
    /// Environment variable holding the secret key's password.
    #[arg(long)]
    password_env: Option<String>,
    /// Samples per character (overrides the sources).
    #[arg(long)]
    samples: Option<usize>,
    /// Target number of feature regions per rig.
    #[arg(long, default_value_t = 1500)]
    regions: usize,
    /// Deformation error in mm above which a sample stores a residual.
    #[arg(long, default_value_t = 0.5)]
    residual_threshold: f32,
}

#[derive(clap::Args)]
pub struct InspectArgs {
    pack: PathBuf,
}

#[derive(clap::Args)]
pub struct VerifyArgs {
    pack: PathBuf,
    /// minisign public key file.
    #[arg(long)]
    key: PathBuf,
}

#[derive(clap::Args)]
pub struct KeygenArgs {
    #[arg(long)]
    public: PathBuf,
    #[arg(long)]
    secret: PathBuf,
    /// Environment variable holding a password to encrypt the secret key with.
    #[arg(long)]
    password_env: Option<String>,
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
pub struct SignArgs {
    pack: PathBuf,
    #[arg(
        long,
        conflicts_with = "signature",
        required_unless_present = "signature"
    )]
    key: Option<PathBuf>,
    #[arg(long)]
    password_env: Option<String>,
    /// A manifest.json.minisig made with `minisign -S -m manifest.json`.
    #[arg(long)]
    signature: Option<PathBuf>,
    /// Where to write the signed pack (default: in place).
    #[arg(short, long)]
    output: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct PreviewArgs {
    #[command(flatten)]
    posing: PosingArgs,
    #[arg(long, default_value_t = 512)]
    size: u32,
    #[arg(short, long)]
    output: PathBuf,
}

#[derive(clap::Args)]
pub struct ExportPlyArgs {
    #[command(flatten)]
    posing: PosingArgs,
    #[arg(short, long)]
    output: PathBuf,
}

/// Which character of which pack, in which scheme and pose, turned how.
#[derive(clap::Args)]
pub struct PosingArgs {
    pack: PathBuf,
    #[arg(long)]
    character: String,
    #[arg(long)]
    scheme: String,
    #[arg(long)]
    pose: Option<String>,
    /// Head rotation X,Y,Z in degrees.
    #[arg(long, value_delimiter = ',', default_values_t = [0.0, 0.0, 0.0])]
    rotate: Vec<f32>,
}

impl PosingArgs {
    /// The pack's bytes and the posing.
    fn read(&self) -> Result<(Vec<u8>, preview::Posing<'_>)> {
        let rotate = match self.rotate[..] {
            [x, y, z] => [x, y, z],
            _ => bail!("--rotate takes three angles, X,Y,Z in degrees"),
        };
        let posing = preview::Posing {
            character: &self.character,
            scheme: &self.scheme,
            pose: self.pose.as_deref(),
            rotate,
        };
        Ok((read(&self.pack)?, posing))
    }
}

fn password(var: &Option<String>) -> Result<Option<String>> {
    var.as_ref()
        .map(|v| {
            std::env::var(v).with_context(|| {
                format!("environment variable {v} (the key's password) is not set")
            })
        })
        .transpose()
}

fn load_secret(path: &Path, var: &Option<String>) -> Result<SecretKey> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the secret key {}", path.display()))?;
    SecretKey::from_text(&text, password(var)?)
        .with_context(|| format!("secret key {}", path.display()))
}

/// Reads a pack: only a regular file (a FIFO would block, a device never ends).
fn read(path: &Path) -> Result<Vec<u8>> {
    let meta =
        std::fs::metadata(path).with_context(|| format!("cannot read {}", path.display()))?;
    if meta.is_dir() {
        bail!("{} is a directory, not a pack", path.display());
    }
    if !meta.is_file() {
        bail!(
            "{} is not a regular file (a FIFO, socket or device), not a pack",
            path.display()
        );
    }
    std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))
}

/// Runs the command `cli` names. With `--json` a failure is JSON on
/// stdout as well (`{"ok": false, "error": ...}`), so that a tool reading
/// stdout never meets silence; the caller still reports it and fails.
pub fn run(cli: Cli) -> Result<()> {
    let json = cli.json;
    let result = match cli.command {
        Command::Build(args) => args.run(json),
        Command::Inspect(args) => args.run(json),
        Command::Verify(args) => args.run(json),
        Command::Keygen(args) => args.run(json),
        Command::Sign(args) => args.run(json),
        Command::Preview(args) => args.run(json),
        Command::ExportPly(args) => args.run(json),
    };
    if let (true, Err(e)) = (json, &result) {
        let chain: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        println!(
            "{}",
            serde_json::json!({"ok": false, "error": format!("{e:#}"), "causes": chain})
        );
    }
    result
}

impl BuildArgs {
    fn run(self, json: bool) -> Result<()> {
        let BuildArgs {
            sources,
            output,
            key,
            password_env,
            samples,
            regions,
            residual_threshold,
        } = self;
        let key = key.map(|k| load_secret(&k, &password_env)).transpose()?;
        let opts = Options {
            samples,
            regions,
            residual_threshold_mm: residual_threshold,
            ..Options::default()
        };
        let progress = Progress::new(!json && std::io::IsTerminal::is_terminal(&std::io::stderr()));
        let built = build::build(&sources, &opts, key.as_ref(), &progress);
        progress.finish();
        let built = built?;
        packing::write_atomic(&output, &built.bytes)
            .with_context(|| format!("cannot write {}", output.display()))?;
        if json {
            println!("{}", serde_json::to_string_pretty(&built.report)?);
        } else {
            print!("{}", built.report.text());
            println!(
                "wrote {} ({} bytes, {}) in {:.1} s",
                output.display(),
                built.bytes.len(),
                if key.is_some() { "signed" } else { "unsigned" },
                built.report.seconds
            );
        }
        Ok(())
    }
}

impl InspectArgs {
    fn run(self, json: bool) -> Result<()> {
        let InspectArgs { pack } = self;
        let bytes = read(&pack)?;
        let summary = inspect::summarise(&bytes).with_context(|| format!("{}", pack.display()))?;
        if json {
            println!("{}", serde_json::to_string_pretty(&summary)?);
        } else {
            inspect::print_human(&summary);
        }
        Ok(())
    }
}

impl VerifyArgs {
    fn run(self, json: bool) -> Result<()> {
        let VerifyArgs { pack, key } = self;
        let bytes = read(&pack)?;
        let pk = read_public_key(&key)?;
        // The signature first: nothing of a forged pack is parsed.
        let (p, _) =
            Pack::open_signed(&bytes, &[&pk]).with_context(|| format!("{}", pack.display()))?;
        p.validate_contents()
            .with_context(|| format!("{}", pack.display()))?;
        let m = &p.manifest;
        if json {
            println!(
                "{}",
                serde_json::json!({"ok": true, "name": m.name, "version": m.version, "sequence": m.sequence, "files": m.files.len()})
            );
        } else {
            println!(
                "{}: good — {} version {} (sequence {}), {} files, signed by {}",
                pack.display(),
                m.name,
                m.version,
                m.sequence,
                m.files.len(),
                key.display()
            );
        }
        Ok(())
    }
}

impl KeygenArgs {
    fn run(self, json: bool) -> Result<()> {
        let KeygenArgs {
            public,
            secret,
            password_env,
            force,
        } = self;
        for p in [&public, &secret] {
            if p.exists() && !force {
                bail!("{} exists; pass --force to replace it", p.display());
            }
        }
        let (pk, sk) = signing::keygen(password(&password_env)?)?;
        packing::write_atomic(&secret, sk.as_bytes())?;
        packing::write_atomic(&public, pk.as_bytes())?;
        say(
            json,
            serde_json::json!({"public": public, "secret": secret}),
            &format!("wrote {} and {}", public.display(), secret.display()),
        );
        Ok(())
    }
}

impl SignArgs {
    fn run(self, json: bool) -> Result<()> {
        let SignArgs {
            pack,
            key,
            password_env,
            signature,
            output,
        } = self;
        let bytes = read(&pack)?;
        let p = Pack::open(&bytes).with_context(|| format!("{}", pack.display()))?;
        let sig = match (key, signature) {
            (Some(k), _) => load_secret(&k, &password_env)?
                .sign(p.manifest_bytes(), &packing::trusted_comment(&p.manifest)),
            (None, Some(s)) => {
                let text = std::fs::read_to_string(&s)
                    .with_context(|| format!("cannot read {}", s.display()))?;
                let wanted = packing::trusted_comment(&p.manifest);
                let given = text
                    .lines()
                    .find_map(|l| l.strip_prefix("trusted comment: "))
                    .unwrap_or("");
                if given != wanted {
                    bail!(
                    "{}: its trusted comment is {given:?}; this pack's signature must carry {wanted:?} (sign with minisign -S ... -t {wanted:?})",
                    s.display()
                );
                }
                text
            }
            (None, None) => bail!("give --key or --signature"),
        };
        let out = packing::resign(&p, &sig)?;
        let dest = output.unwrap_or(pack);
        packing::write_atomic(&dest, &out)?;
        say(
            json,
            serde_json::json!({"signed": dest}),
            &format!("signed {} (signature over {MANIFEST})", dest.display()),
        );
        Ok(())
    }
}

impl PreviewArgs {
    fn run(self, json: bool) -> Result<()> {
        let PreviewArgs {
            posing,
            size,
            output,
        } = self;
        let (bytes, pose) = posing.read()?;
        let view = preview::View { posing: pose, size };
        let pix =
            preview::render(&bytes, &view).with_context(|| format!("{}", posing.pack.display()))?;
        let png = pix.encode_png().context("cannot encode the PNG")?;
        packing::write_atomic(&output, &png)?;
        say(
            json,
            serde_json::json!({"wrote": output, "width": pix.width(), "height": pix.height()}),
            &format!("wrote {}", output.display()),
        );
        Ok(())
    }
}

impl ExportPlyArgs {
    fn run(self, json: bool) -> Result<()> {
        let ExportPlyArgs { posing, output } = self;
        let (bytes, pose) = posing.read()?;
        let mut ply = Vec::new();
        let done = ply::export(&bytes, &pose, &mut ply)
            .with_context(|| format!("{}", posing.pack.display()))?;
        packing::write_atomic(&output, &ply)?;
        say(
            json,
            serde_json::json!({"wrote": output, "splats": done.splats, "bytes": done.bytes}),
            &format!(
                "wrote {} ({} splats, {} bytes)",
                output.display(),
                done.splats,
                done.bytes
            ),
        );
        Ok(())
    }
}

fn say(json: bool, value: serde_json::Value, text: &str) {
    if json {
        println!("{value}");
    } else {
        println!("{text}");
    }
}

/// A minisign public key file: a regular file of at most a few lines.
fn read_public_key(path: &Path) -> Result<String> {
    use std::io::Read;
    let meta = std::fs::metadata(path)
        .with_context(|| format!("cannot read the public key {}", path.display()))?;
    if !meta.is_file() {
        bail!("{}: the public key is not a regular file", path.display());
    }
    let max = lianpu_format::pack::MAX_PUBLIC_KEY_BYTES;
    let mut text = String::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(max as u64 + 1).read_to_string(&mut text))
        .with_context(|| format!("cannot read the public key {}", path.display()))?;
    if text.len() > max {
        bail!(
            "{}: over {max} bytes, not a minisign public key",
            path.display()
        );
    }
    Ok(text)
}
