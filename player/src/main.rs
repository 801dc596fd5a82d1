//! `lianpu-player`: so far the offscreen half of the kiosk player. `render`
//! draws one character of a pack through the real GPU pipeline (the same
//! one the kiosk will use) into a PNG.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use glam::{Mat3, Vec3};
use lianpu_anim::cut::Camera;
use lianpu_anim::pose::{self, Deformed};
use lianpu_format::colours::ColourColumn;
use lianpu_format::features::FeatureTable;
use lianpu_format::pack::Pack;
use lianpu_format::poses::PoseLibrary;
use lianpu_format::tree::SplatTree;
use lianpu_render::{Face, Gpu, Target};

#[derive(Parser)]
#[command(name = "lianpu-player", version, about = "The Lianpu kiosk player")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Draw one character into a PNG through the GPU pipeline.
    Render {
        #[arg(long)]
        pack: PathBuf,
        /// minisign public key: refuse a pack it did not sign.
        #[arg(long)]
        key: Option<PathBuf>,
        #[arg(long)]
        character: String,
        #[arg(long)]
        scheme: String,
        /// A pose, or a blend: `smile_open=0.6,aah=0.4`.
        #[arg(long)]
        pose: Option<String>,
        /// Head rotation X,Y,Z in degrees.
        #[arg(long, value_delimiter = ',', default_values_t = [0.0, 0.0, 0.0])]
        rotate: Vec<f32>,
        /// Picture size, WIDTHxHEIGHT.
        #[arg(long, default_value = "640x480")]
        size: String,
        /// Level-of-detail threshold: splats smaller than this many pixels.
        #[arg(long, default_value_t = 1.0)]
        threshold: f32,
        #[arg(short, long)]
        output: PathBuf,
    },
}

fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once('x')
        .context("--size is WIDTHxHEIGHT, e.g. 640x480")?;
    let (w, h): (u32, u32) = (w.parse()?, h.parse()?);
    if !(16..=8192).contains(&w) || !(16..=8192).contains(&h) {
        bail!("--size {w}x{h}: each side must be 16 to 8192 pixels");
    }
    Ok((w, h))
}

fn parse_pose(s: &str, poses: &PoseLibrary) -> Result<Vec<(u16, f32)>> {
    s.split(',')
        .map(|part| {
            let (name, w) = match part.split_once('=') {
                Some((n, w)) => (
                    n,
                    w.parse::<f32>().with_context(|| format!("weight of {n}"))?,
                ),
                None => (part, 1.0),
            };
            let i = poses.find(name.trim()).with_context(|| {
                format!(
                    "no pose {name:?}; the poses are {}",
                    poses
                        .poses
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })?;
            Ok((i as u16, w))
        })
        .collect()
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render {
            pack,
            key,
            character,
            scheme,
            pose,
            rotate,
            size,
            threshold,
            output,
        } => {
            if rotate.len() != 3 {
                bail!("--rotate takes three angles, X,Y,Z in degrees");
            }
            let (w, h) = parse_size(&size)?;
            let bytes =
                std::fs::read(&pack).with_context(|| format!("cannot read {}", pack.display()))?;
            let p = Pack::open(&bytes).with_context(|| format!("{}", pack.display()))?;
            p.validate_contents()
                .with_context(|| format!("{}", pack.display()))?;
            if let Some(key) = key {
                let pk = std::fs::read_to_string(&key)
                    .with_context(|| format!("cannot read {}", key.display()))?;
                p.verify_signature(&pk)
                    .with_context(|| format!("{}", pack.display()))?;
            }
            let c = p
                .manifest
                .characters
                .iter()
                .find(|c| c.id == character)
                .with_context(|| format!("no character {character:?} in this pack"))?;
            let s = c
                .schemes
                .iter()
                .find(|s| s.id == scheme)
                .with_context(|| format!("character {character} has no scheme {scheme:?}"))?;
            let file = |path: &str| p.file(path).with_context(|| format!("{path} is missing"));
            let tree = SplatTree::parse(file(&c.tree)?)?;
            let features = FeatureTable::parse(file(&c.features)?)?;
            let poses = PoseLibrary::parse(file(&c.poses)?)?;
            let colours =
                ColourColumn::parse(file(&s.file)?, tree.header.tree_id, tree.node_count())?;
            let weights = match &pose {
                Some(s) => parse_pose(s, &poses)?,
                None => Vec::new(),
            };
            let neutral = pose::frames(&features, &pose::points(&features, &poses, &[]));
            let def = Deformed::new(&features, &poses, &neutral, &weights).without_residuals();

            let gpu = Gpu::new()?;
            tracing::info!(
                "GPU: {} ({:?})",
                gpu.adapter_info.name,
                gpu.adapter_info.backend
            );
            let face = Face::new(&gpu, &tree, &colours);
            face.set_pose(&gpu, &def, &neutral);
            // Frame the whole head; a head rotation turns the camera the other way.
            let root = tree.upper(0)?;
            let (centre, radius) = (Vec3::from(root.centre), root.radius);
            let fov = 30.0f32;
            let distance = radius / (0.5 * fov.to_radians()).sin() * 1.05;
            let turn = (Mat3::from_rotation_z(rotate[2].to_radians())
                * Mat3::from_rotation_y(rotate[1].to_radians())
                * Mat3::from_rotation_x(rotate[0].to_radians()))
            .transpose();
            let eye = centre + turn * Vec3::new(0.0, 0.0, distance);
            let camera =
                Camera::looking_at(eye, centre, fov, w, h, distance * 0.05, distance * 4.0);
            let target = Target::new(&gpu, w, h);
            face.render(&gpu, &camera, threshold, &target);
            let rgba = target.read_rgba(&gpu)?;
            let drawn = face.read_cut(&gpu)?.len();
            let file = std::fs::File::create(&output)
                .with_context(|| format!("cannot write {}", output.display()))?;
            let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
            enc.set_color(png::ColorType::Rgba);
            enc.write_header()?.write_image_data(&rgba)?;
            println!(
                "wrote {} ({w}x{h}, {drawn} splats of {} nodes, on {})",
                output.display(),
                tree.node_count(),
                gpu.adapter_info.name
            );
        }
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("LIANPU_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
