//! Pictures without a window, through the same renderer the kiosk uses:
//! one character posed, turned and framed into a PNG (`render`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use lianpu_render::{Cut, Face, Gpu, Lighting, Renderer, Shape, Target, View, OFFSCREEN_FORMAT};

use crate::args::{self, PackArgs};
use crate::library::Character;
use crate::scene;
use crate::show::loader::Prepared;

/// What one picture shows.
#[derive(Clone, Debug)]
pub struct Shot {
    pub weights: Vec<(u16, f32)>,
    pub rotation: [f32; 3],
    pub zoom: f32,
    pub shape: Shape,
    pub threshold_px: f32,
    /// Splats at most this many pixels across are drawn by the compute
    /// rasteriser (0: every splat by the raster draw).
    pub small_px: f32,
    pub light: Lighting,
}

impl Default for Shot {
    fn default() -> Shot {
        Shot {
            weights: Vec::new(),
            rotation: [0.0; 3],
            zoom: 1.0,
            shape: Shape::Round,
            threshold_px: 1.0,
            small_px: 0.0,
            light: Lighting::default(),
        }
    }
}

/// Draws `shot` of `character` (its face already on the GPU) into `target`
/// and reads it back; returns the picture and the splats drawn.
pub fn render(
    gpu: &Gpu,
    renderer: &Renderer,
    face: &mut Face,
    character: &Character,
    shot: &Shot,
    target: &Target,
) -> Result<(Vec<u8>, usize)> {
    let def = character.deformed(&shot.weights);
    face.set_pose(gpu, &def, &character.neutral);
    let camera = scene::framing(
        character.head,
        shot.rotation,
        shot.zoom,
        target.width,
        target.height,
    );
    let view = View {
        camera: &camera,
        leaf_reach: f32::INFINITY,
        cut: if shot.small_px > 0.0 {
            Cut::Hybrid {
                threshold_px: shot.threshold_px,
                small_px: shot.small_px,
            }
        } else {
            Cut::Lod(shot.threshold_px)
        },
        shape: shot.shape,
        light: shot.light,
    };
    renderer.render_to(gpu, face, &view, target);
    let rgba = target.read_rgba(gpu)?;
    let drawn = face.read_cut(gpu)?.len();
    Ok((rgba, drawn))
}

/// The background as an sRGB offscreen picture stores it.
pub fn background_rgba() -> [u8; 3] {
    lianpu_render::BACKGROUND.map(|c| {
        let s = if c <= 0.003_130_8 {
            12.92 * c
        } else {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    })
}

pub fn write_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    enc.set_color(png::ColorType::Rgba);
    enc.write_header()?.write_image_data(rgba)?;
    Ok(())
}

/// A device and a renderer for pictures that no window shows.
pub fn offscreen_gpu() -> Result<(Gpu, Renderer)> {
    let gpu = Gpu::new()?;
    tracing::info!(
        "GPU: {} ({:?})",
        gpu.adapter_info.name,
        gpu.adapter_info.backend
    );
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    Ok((gpu, renderer))
}

/// `render`: one character into a PNG.
#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pack: PackArgs,
    #[arg(long)]
    character: String,
    /// A scheme id, or `LEFT/RIGHT` for a split face made at run time.
    #[arg(long)]
    scheme: String,
    /// A pose, or a blend: `smile_open=0.6,aah=0.4`.
    #[arg(long)]
    pose: Option<String>,
    /// Head rotation X,Y,Z in degrees.
    #[arg(long, value_delimiter = ',', default_values_t = [0.0, 0.0, 0.0])]
    rotate: Vec<f32>,
    /// 1 frames the whole head; larger values close in on its centre.
    #[arg(long, default_value_t = 1.0)]
    zoom: f32,
    /// square, round, quad, triangle, gaussian or sphere.
    #[arg(long, default_value = "round")]
    shape: Shape,
    /// Picture size, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480")]
    size: String,
    /// Level-of-detail threshold: splats smaller than this many pixels.
    #[arg(long, default_value_t = 1.0)]
    threshold: f32,
    /// Draw splats at most this many pixels across with the compute
    /// rasteriser (0: every splat by the raster draw).
    #[arg(long, default_value_t = 0.0)]
    small: f32,
    /// The paint as it is, without the portrait lights.
    #[arg(long)]
    unlit: bool,
    /// Each splat in its one colour, not the scheme's paint texture (as a
    /// pack without textures draws).
    #[arg(long)]
    colours: bool,
    #[arg(short, long)]
    output: PathBuf,
}

impl RenderArgs {
    pub fn run(self) -> Result<()> {
        let rotation: [f32; 3] = self
            .rotate
            .try_into()
            .ok()
            .context("--rotate takes three angles, X,Y,Z in degrees")?;
        let (w, h) = args::parse_size(&self.size)?;
        let loaded = self.pack.open()?;
        let prepared = Prepared::new(&loaded, &self.character, &self.scheme)?;
        let weights = match &self.pose {
            Some(p) => prepared
                .character
                .parse_pose(p)
                .map_err(anyhow::Error::msg)?,
            None => Vec::new(),
        };
        let (gpu, renderer) = offscreen_gpu()?;
        let mut on = prepared.onto_gpu(&gpu, &renderer, &loaded, crate::show::loader::WHOLE)?;
        if self.colours {
            on.face.set_paint(&gpu, lianpu_render::Paint::Colours);
        }
        let target = Target::new(&gpu, &renderer, w, h);
        let shot = Shot {
            weights,
            rotation,
            zoom: self.zoom,
            shape: self.shape,
            threshold_px: self.threshold,
            small_px: self.small,
            light: if self.unlit {
                Lighting::UNLIT
            } else {
                Lighting::default()
            },
        };
        let (rgba, drawn) = render(&gpu, &renderer, &mut on.face, &on.character, &shot, &target)?;
        write_png(&self.output, w, h, &rgba)?;
        println!(
            "wrote {} ({w}x{h}, {drawn} {} splats of {} nodes, on {})",
            self.output.display(),
            self.shape,
            on.face.loaded().1,
            gpu.adapter_info.name
        );
        Ok(())
    }
}
