//! `lianpu-player bench`: fixed scenes drawn four ways in the same run:
//! the GPU path (the kiosk's: one compute cut, one indirect draw), the
//! hybrid path (the same cut, its small splats drawn by the compute
//! rasteriser), the CPU reference path (the QSplat recursion on the CPU,
//! its splats uploaded and drawn by the same draw) and a draw-everything
//! path (every leaf, no culling, no level of detail). Each frame is timed
//! from the start of its CPU work to the GPU finishing it. Figures, not a
//! test.

use std::sync::Arc;
use std::time::Instant;

use anyhow::Result;
use lianpu_anim::clip;
use lianpu_anim::cut::cut;
use lianpu_anim::lod::{FrameStats, LodConfig, LodController};
use lianpu_anim::pose::{self, Deformed};
use lianpu_format::tree::SplatTree;
use lianpu_render::{
    splat_for, Cut, Face, Gpu, Lighting, PassTimer, Renderer, Shape, SmallRaster, Target, View,
};
use serde::Serialize;

use crate::args;
use crate::library::{Character, LoadedPack};
use crate::offscreen;
use crate::scene;
use crate::show::loader::{self, OnGpu};

#[derive(Clone, Debug)]
pub struct Scene {
    pub name: &'static str,
    pub width: u32,
    pub height: u32,
    pub zoom: f32,
    /// Framed as the kiosk frames a face (crown to chin over 80% of the
    /// height), not as the whole bounding sphere.
    pub portrait: bool,
}

pub const SCENES: [Scene; 5] = [
    Scene {
        name: "whole face 1280x720",
        width: 1280,
        height: 720,
        zoom: 1.0,
        portrait: false,
    },
    Scene {
        name: "whole face 1920x1080",
        width: 1920,
        height: 1080,
        zoom: 1.0,
        portrait: false,
    },
    Scene {
        name: "close-up 1280x720",
        width: 1280,
        height: 720,
        zoom: 6.0,
        portrait: false,
    },
    Scene {
        name: "portrait 1280x720",
        width: 1280,
        height: 720,
        zoom: 1.0,
        portrait: true,
    },
    // The kiosk's own framing on a full-HD screen (the GPU goal's scene).
    Scene {
        name: "portrait 1920x1080",
        width: 1920,
        height: 1080,
        zoom: 1.0,
        portrait: true,
    },
];

/// One path's figures in a scene's, where it was run.
type PathOf = fn(&SceneFigures) -> Option<&PathFigures>;

/// For each scene and path, the most samples of any pack whose frames
/// held `fps` (p99 within one display interval): the benchmark's "largest
/// pack that holds 60 fps". Scenes and paths no pack held are left out.
pub fn largest_holding(all: &[SceneFigures], fps: f32) -> Vec<String> {
    let interval_ms = 1000.0 / fps;
    let mut scenes: Vec<&str> = all.iter().map(|f| f.scene.as_str()).collect();
    scenes.dedup();
    let mut out = Vec::new();
    for scene in scenes {
        let of_scene = || all.iter().filter(move |f| f.scene == scene);
        let paths: [(&str, PathOf); 3] = [
            ("GPU path", |f| Some(&f.gpu)),
            ("hybrid", |f| Some(&f.hybrid)),
            ("hybrid 2-pass", |f| f.hybrid_two_pass.as_ref()),
        ];
        for (name, path) in paths {
            let held = of_scene()
                .filter(|f| path(f).is_some_and(|p| p.frames > 0 && p.p99_ms <= interval_ms))
                .map(|f| f.samples)
                .max();
            if let Some(samples) = held {
                out.push(format!(
                    "{scene}, {name}: {samples} samples hold {fps} fps (p99 within {interval_ms:.1} ms)"
                ));
            }
        }
    }
    out
}

#[derive(Clone, Copy, Debug)]
pub struct Settings {
    pub frames: usize,
    /// Stop a path after this long (at least 3 frames), so the slow paths
    /// at 4 M samples finish on a software rasteriser.
    pub max_seconds: f32,
    pub threshold_px: f32,
    /// The hybrid path's largest compute-drawn splat, pixels across.
    pub small_px: f32,
    pub shape: Shape,
}

#[derive(Debug, Serialize)]
pub struct PathFigures {
    pub frames: usize,
    pub median_ms: f32,
    pub p99_ms: f32,
    pub splats: u32,
    /// Where the frames' time went (medians over the timed frames).
    pub breakdown: Breakdown,
}

/// A path's frame in parts, each the median over the timed frames, ms.
/// The CPU's parts follow one another and make the frame; the GPU's passes
/// run inside `wait`.
#[derive(Debug, Default, Serialize)]
pub struct Breakdown {
    /// The clip sampled and the regions' frames posed (the deformation).
    pub pose_ms: f32,
    /// The upper tree's bounding spheres (GPU cut paths).
    pub upper_spheres_ms: f32,
    /// Region records and residuals packed and queued (GPU cut paths), or
    /// the splats uploaded (the CPU reference path).
    pub uploads_ms: f32,
    /// The CPU reference path's cut and its splats (QSplat's recursion).
    pub cpu_cut_ms: f32,
    /// The frame's commands encoded and submitted.
    pub encode_ms: f32,
    /// Waiting for the GPU to finish the frame.
    pub wait_ms: f32,
    /// Each pass's GPU time, in the frame's order (timestamp queries;
    /// empty where the device has none).
    pub passes: Vec<PassMs>,
    /// From the first pass's start to the last pass's end: the passes and
    /// the clears and copies between them.
    pub gpu_span_ms: f32,
}

#[derive(Debug, Serialize)]
pub struct PassMs {
    pub pass: String,
    pub ms: f32,
}

impl Breakdown {
    /// The CPU's parts together: the frame, measured piece by piece.
    pub fn cpu_sum_ms(&self) -> f32 {
        self.pose_ms
            + self.upper_spheres_ms
            + self.uploads_ms
            + self.cpu_cut_ms
            + self.encode_ms
            + self.wait_ms
    }

    /// One line: "pose 1.2, upper 0.3, ... = 66.0 ms; GPU cut 40.0, draw 20.0 (span 61.0)".
    pub fn line(&self) -> String {
        let mut cpu = vec![format!("pose {:.1}", self.pose_ms)];
        for (name, ms) in [
            ("upper spheres", self.upper_spheres_ms),
            ("CPU cut", self.cpu_cut_ms),
            ("uploads", self.uploads_ms),
        ] {
            if ms > 0.0 {
                cpu.push(format!("{name} {ms:.1}"));
            }
        }
        cpu.push(format!("encode {:.1}", self.encode_ms));
        cpu.push(format!("wait {:.1}", self.wait_ms));
        let gpu = if self.passes.is_empty() {
            "no GPU timestamps".to_string()
        } else {
            let passes: Vec<String> = self
                .passes
                .iter()
                .map(|p| format!("{} {:.1}", p.pass, p.ms))
                .collect();
            format!("GPU {} (span {:.1})", passes.join(", "), self.gpu_span_ms)
        };
        format!("{} = {:.1} ms; {gpu}", cpu.join(", "), self.cpu_sum_ms())
    }
}

/// Per-frame parts, gathered for their medians.
#[derive(Default)]
struct Parts {
    pose: Vec<f32>,
    upper_spheres: Vec<f32>,
    uploads: Vec<f32>,
    cpu_cut: Vec<f32>,
    encode: Vec<f32>,
    wait: Vec<f32>,
    passes: Vec<(&'static str, Vec<f32>)>,
    span: Vec<f32>,
}

/// The median as the frame's own (`FrameStats::frame_quantile`) takes it.
fn median(v: &[f32]) -> f32 {
    lianpu_anim::lod::quantile(v, 0.5).unwrap_or(0.0)
}

impl Parts {
    fn pass(&mut self, pass: &'static str, ms: f32) {
        match self.passes.iter_mut().find(|(p, _)| *p == pass) {
            Some((_, v)) => v.push(ms),
            None => self.passes.push((pass, vec![ms])),
        }
    }

    fn breakdown(&self) -> Breakdown {
        Breakdown {
            pose_ms: median(&self.pose),
            upper_spheres_ms: median(&self.upper_spheres),
            uploads_ms: median(&self.uploads),
            cpu_cut_ms: median(&self.cpu_cut),
            encode_ms: median(&self.encode),
            wait_ms: median(&self.wait),
            passes: self
                .passes
                .iter()
                .map(|(p, v)| PassMs {
                    pass: p.to_string(),
                    ms: median(v),
                })
                .collect(),
            gpu_span_ms: median(&self.span),
        }
    }
}

#[derive(Debug, Serialize)]
pub struct SceneFigures {
    pub scene: String,
    pub character: String,
    pub samples: u32,
    pub nodes: u32,
    pub gpu: PathFigures,
    pub hybrid: PathFigures,
    /// Of the hybrid path's splats, those drawn in compute.
    pub hybrid_small: u32,
    /// The compute rasteriser's way in `hybrid` (`SmallRaster`).
    pub hybrid_way: String,
    /// The same hybrid frame the two-pass way, where `hybrid` took the
    /// one-pass way (so both are measured in one run).
    pub hybrid_two_pass: Option<PathFigures>,
    pub cpu: PathFigures,
    pub everything: PathFigures,
    /// Share of the samples the GPU path did not draw (culled or merged
    /// into coarser splats).
    pub cull_ratio: f32,
    /// Pixels the GPU path's picture covers (not background).
    pub covered_px: u32,
    /// The GPU path's splats per covered pixel.
    pub splats_per_px: f32,
    /// The face's GPU buffers (tree, splat list, frontiers, the rest) and
    /// this scene's per-size attachments, bytes.
    pub gpu_memory: GpuMemory,
}

#[derive(Debug, Serialize)]
pub struct GpuMemory {
    pub tree: u64,
    pub splat_list: u64,
    pub frontiers: u64,
    pub other: u64,
    pub paint: u64,
    pub attachments: u64,
    pub total: u64,
}

#[derive(Debug, Serialize)]
pub struct ControllerFigures {
    pub character: String,
    pub samples: u32,
    pub width: u32,
    pub height: u32,
    pub target_fps: f32,
    pub settle_seconds: f32,
    pub frames: usize,
    pub deadline_misses: usize,
    pub miss_percent: f32,
    pub median_ms: f32,
    pub p99_ms: f32,
    pub median_splats: u32,
    pub threshold_held_px: f32,
    /// The threshold after the load dropped (the face framed smaller).
    pub threshold_after_drop_px: f32,
}

struct Bench<'a> {
    gpu: &'a Gpu,
    renderer: &'a Renderer,
    /// Per-pass GPU times, where the device has timestamps.
    timer: Option<PassTimer>,
    character: Arc<Character>,
    /// Parsed once: the CPU reference path walks it every frame.
    tree: SplatTree<'a>,
    first_children: Vec<u32>,
    face: Face,
    colours: Vec<u8>,
}

impl<'a> Bench<'a> {
    /// Character `id`'s tree on the GPU in its first scheme.
    fn new(
        gpu: &'a Gpu,
        renderer: &'a Renderer,
        pack: &'a LoadedPack,
        id: &str,
    ) -> Result<Bench<'a>> {
        let scheme = &pack.entry(id)?.schemes[0].id;
        let OnGpu {
            character, face, ..
        } = loader::on_gpu(gpu, renderer, pack, id, scheme)?;
        let tree = pack.tree(&character.entry)?;
        let colours = character.colours(pack, scheme)?;
        Ok(Bench {
            gpu,
            renderer,
            timer: PassTimer::new(gpu),
            character,
            face,
            first_children: tree.first_children(),
            tree,
            colours,
        })
    }

    /// The pose `frame` frames into the character's first clip, at 60 Hz.
    fn pose(&self, frame: usize) -> (Deformed, [f32; 3]) {
        let c = &self.character;
        let (weights, rotation) = match c.tracks.first() {
            Some((_, track)) => {
                let s = clip::sample(track, frame as f64 * 1000.0 / 60.0);
                (s.state.weights, s.state.rotation)
            }
            None => (Vec::new(), [0.0; 3]),
        };
        (c.deformed(&weights), rotation)
    }

    fn run_path(
        &mut self,
        scene: &Scene,
        target: &Target,
        settings: &Settings,
        path: Cut,
    ) -> Result<PathFigures> {
        let (tree, first) = (&self.tree, &self.first_children);
        let mut stats = FrameStats::default();
        let started = Instant::now();
        let mut last_splats = 0;
        let mut parts = Parts::default();
        let ms = |t: Instant| t.elapsed().as_secs_f32() * 1000.0;
        for frame in 0..settings.frames + 2 {
            let t0 = Instant::now();
            let (def, rotation) = self.pose(frame);
            let pose_ms = ms(t0);
            let head = if scene.portrait {
                self.character.head
            } else {
                scene::whole_sphere(self.character.bounds)
            };
            let camera = scene::framing(head, rotation, scene.zoom, scene.width, scene.height);
            let t1 = Instant::now();
            let (cut_kind, cpu_cut_ms, upper_ms, uploads_ms) = match path {
                Cut::Uploaded => {
                    let spheres = pose::spheres(tree, &def, &self.character.neutral);
                    let drawn = pose::drawn_radii(tree, &def, &spheres);
                    let c = cut(
                        tree,
                        first,
                        &spheres,
                        &drawn,
                        &camera,
                        settings.threshold_px,
                    );
                    let splats: Vec<_> = c
                        .nodes
                        .iter()
                        .map(|&i| {
                            let centre = spheres[i as usize].0;
                            splat_for(tree, i, (centre, drawn[i as usize]), &self.colours)
                        })
                        .collect();
                    last_splats = splats.len() as u32;
                    let cpu_cut_ms = ms(t1);
                    let t2 = Instant::now();
                    self.face.upload_splats(self.gpu, &splats);
                    (Cut::Uploaded, cpu_cut_ms, 0.0, ms(t2))
                }
                other => {
                    self.face.set_pose(self.gpu, &def, &self.character.neutral);
                    let t = self.face.pose_times();
                    (
                        other,
                        0.0,
                        t.upper_spheres.as_secs_f32() * 1000.0,
                        t.uploads.as_secs_f32() * 1000.0,
                    )
                }
            };
            let view = View {
                camera: &camera,
                leaf_reach: f32::INFINITY,
                cut: cut_kind,
                shape: settings.shape,
                light: Lighting::default(),
            };
            let t3 = Instant::now();
            self.renderer
                .render_to_timed(self.gpu, &self.face, &view, target, self.timer.as_ref());
            let encode_ms = ms(t3);
            let t4 = Instant::now();
            self.gpu.wait()?;
            let wait_ms = ms(t4);
            let took = t0.elapsed().as_secs_f32();
            // Read after the frame's time is taken.
            let passes = match &self.timer {
                Some(t) => Some(t.read(self.gpu)?),
                None => None,
            };
            // Two warm-up frames (pipeline compilation, first uploads).
            if frame >= 2 {
                stats.record(took, 0, f32::INFINITY);
                parts.pose.push(pose_ms);
                parts.upper_spheres.push(upper_ms);
                parts.uploads.push(uploads_ms);
                parts.cpu_cut.push(cpu_cut_ms);
                parts.encode.push(encode_ms);
                parts.wait.push(wait_ms);
                if let Some((times, span)) = passes {
                    for p in times {
                        parts.pass(p.pass, p.ms as f32);
                    }
                    parts.span.push(span as f32);
                }
            }
            if frame >= 4 && started.elapsed().as_secs_f32() > settings.max_seconds {
                break;
            }
        }
        if path != Cut::Uploaded {
            // Outside the timed frames: how many splats the last one drew.
            last_splats = self.face.read_cut(self.gpu)?.len() as u32;
        }
        Ok(PathFigures {
            frames: stats.frames(),
            median_ms: stats.frame_quantile(0.5).unwrap_or(0.0) * 1000.0,
            p99_ms: stats.frame_quantile(0.99).unwrap_or(0.0) * 1000.0,
            splats: last_splats,
            breakdown: parts.breakdown(),
        })
    }
}

pub fn run_scenes(
    gpu: &Gpu,
    renderer: &Renderer,
    pack: &LoadedPack,
    id: &str,
    scenes: &[Scene],
    settings: &Settings,
    mut report: impl FnMut(&SceneFigures),
) -> Result<Vec<SceneFigures>> {
    let mut bench = Bench::new(gpu, renderer, pack, id)?;
    let character = bench.character.clone();
    // The two-pass way needs its own pipelines, face and targets.
    let two_pass = (renderer.small_raster() == SmallRaster::Packed64).then(|| {
        Renderer::with_small_raster(gpu, renderer.colour_format, SmallRaster::DepthThenColour)
    });
    let mut bench_two_pass = two_pass
        .as_ref()
        .map(|r| Bench::new(gpu, r, pack, id))
        .transpose()?;
    let header = bench.tree.header;
    let mut out = Vec::new();
    for scene in scenes {
        let target = Target::new(gpu, renderer, scene.width, scene.height);
        let gpu_path = bench.run_path(scene, &target, settings, Cut::Lod(settings.threshold_px))?;
        let covered_px = covered(&target.read_rgba(gpu)?);
        let hybrid = Cut::Hybrid {
            threshold_px: settings.threshold_px,
            small_px: settings.small_px,
        };
        let hybrid_path = bench.run_path(scene, &target, settings, hybrid)?;
        let hybrid_small = bench.face.read_counts(gpu)?[1];
        let hybrid_two_pass = match bench_two_pass.as_mut() {
            Some(b) => {
                let target = Target::new(gpu, b.renderer, scene.width, scene.height);
                Some(b.run_path(scene, &target, settings, hybrid)?)
            }
            None => None,
        };
        let cpu_path = bench.run_path(scene, &target, settings, Cut::Uploaded)?;
        let everything = bench.run_path(scene, &target, settings, Cut::Everything)?;
        let samples = header.sample_count;
        let m = bench.face.memory();
        let gpu_memory = GpuMemory {
            tree: m.tree,
            splat_list: m.splat_list,
            frontiers: m.frontiers,
            other: m.other,
            paint: m.paint,
            attachments: target.attachments.gpu_bytes,
            total: bench.face.gpu_bytes() + target.attachments.gpu_bytes,
        };
        let figures = SceneFigures {
            gpu_memory,
            scene: scene.name.into(),
            character: character.entry.id.clone(),
            samples,
            nodes: header.node_count,
            cull_ratio: 1.0 - gpu_path.splats as f32 / samples as f32,
            covered_px,
            splats_per_px: gpu_path.splats as f32 / covered_px.max(1) as f32,
            gpu: gpu_path,
            hybrid: hybrid_path,
            hybrid_small,
            hybrid_way: format!("{:?}", renderer.small_raster()),
            hybrid_two_pass,
            cpu: cpu_path,
            everything,
        };
        report(&figures);
        out.push(figures);
    }
    Ok(out)
}

/// The LOD controller holding `fps` on the GPU path: `settle` seconds to
/// settle, `measure` seconds measured, then the load drops (the face
/// framed at half size) for `measure` seconds more.
pub fn run_controller(
    gpu: &Gpu,
    renderer: &Renderer,
    pack: &LoadedPack,
    id: &str,
    (width, height): (u32, u32),
    fps: f32,
    (settle, measure): (f32, f32),
) -> Result<ControllerFigures> {
    let mut bench = Bench::new(gpu, renderer, pack, id)?;
    let character = bench.character.clone();
    let target = Target::new(gpu, renderer, width, height);
    let mut lod = LodController::new(LodConfig::for_rate(fps, 4_000_000), 0.5);
    let interval = 1.0 / fps;
    let mut held = FrameStats::default();
    let mut frame = 0;
    let mut threshold_held = 0.0;
    let mut phase_start = Instant::now();
    // 0: settling, 1: measured, 2: lighter load.
    let mut phase = 0;
    let mut splats_seen = 0u32;
    loop {
        let zoom = if phase == 2 { 0.5 } else { 1.0 };
        let t0 = Instant::now();
        let (def, rotation) = bench.pose(frame);
        let camera = scene::framing(
            scene::whole_sphere(character.bounds),
            rotation,
            zoom,
            width,
            height,
        );
        bench.face.set_pose(gpu, &def, &character.neutral);
        let view = View {
            camera: &camera,
            leaf_reach: f32::INFINITY,
            cut: Cut::Lod(lod.threshold_px()),
            shape: Shape::Round,
            light: Lighting::default(),
        };
        renderer.render_to(gpu, &bench.face, &view, &target);
        gpu.wait()?;
        let took = t0.elapsed().as_secs_f32();
        // The kiosk reads no splat count back inside a frame, so the
        // controller works from time alone; the count is sampled here,
        // outside the timing, every tenth frame.
        if frame % 10 == 0 {
            splats_seen = bench.face.read_cut(gpu)?.len() as u32;
        }
        if phase == 1 {
            held.record(took, splats_seen, interval);
        }
        let room = bench.face.splat_room().unwrap_or(u32::MAX);
        lod.update_within(took, splats_seen, room);
        tracing::debug!(
            "controller frame {frame}: {:.1} ms, threshold {:.2} px, cap {:.2} px",
            took * 1000.0,
            lod.threshold_px(),
            lod.cap_px()
        );
        frame += 1;
        let elapsed = phase_start.elapsed().as_secs_f32();
        match phase {
            0 if elapsed > settle => {
                phase = 1;
                phase_start = Instant::now();
            }
            1 if elapsed > measure => {
                threshold_held = lod.threshold_px();
                phase = 2;
                phase_start = Instant::now();
            }
            2 if elapsed > measure => break,
            _ => {}
        }
    }
    Ok(ControllerFigures {
        character: character.entry.id.clone(),
        samples: bench.tree.header.sample_count,
        width,
        height,
        target_fps: fps,
        settle_seconds: settle,
        frames: held.frames(),
        deadline_misses: held.deadline_misses(),
        miss_percent: 100.0 * held.deadline_misses() as f32 / held.frames().max(1) as f32,
        median_ms: held.frame_quantile(0.5).unwrap_or(0.0) * 1000.0,
        p99_ms: held.frame_quantile(0.99).unwrap_or(0.0) * 1000.0,
        median_splats: held.splat_quantile(0.5).unwrap_or(0),
        threshold_held_px: threshold_held,
        threshold_after_drop_px: lod.threshold_px(),
    })
}

/// Pixels of an offscreen picture that are not the background.
fn covered(rgba: &[u8]) -> u32 {
    let bg = crate::offscreen::background_rgba();
    rgba.chunks_exact(4)
        .filter(|p| (0..3).any(|k| p[k].abs_diff(bg[k]) > 2))
        .count() as u32
}

pub fn table_header() -> String {
    format!(
        "{:<22} {:>9} {:>22} {:>22} {:>22} {:>22} {:>22} {:>9} {:>8} {:>9} {:>6} {:>8}",
        "scene",
        "samples",
        "GPU ms med/p99",
        "hybrid ms med/p99",
        "hybrid 2-pass med/p99",
        "CPU ref ms med/p99",
        "everything ms med/p99",
        "splats",
        "small",
        "splats/px",
        "cull",
        "GPU MiB"
    )
}

pub fn table_row(f: &SceneFigures) -> String {
    let p = |p: &PathFigures| format!("{:.1}/{:.1} ({})", p.median_ms, p.p99_ms, p.frames);
    format!(
        "{:<22} {:>9} {:>22} {:>22} {:>22} {:>22} {:>22} {:>9} {:>8} {:>9.2} {:>5.0}% {:>8.1}",
        f.scene,
        f.samples,
        p(&f.gpu),
        p(&f.hybrid),
        f.hybrid_two_pass.as_ref().map_or("-".into(), p),
        p(&f.cpu),
        p(&f.everything),
        f.gpu.splats,
        f.hybrid_small,
        f.splats_per_px,
        f.cull_ratio * 100.0,
        f.gpu_memory.total as f64 / (1024.0 * 1024.0)
    )
}

/// Each path's breakdown under its scene's row.
pub fn breakdown_lines(f: &SceneFigures) -> Vec<String> {
    let mut paths = vec![("GPU path", &f.gpu), ("hybrid", &f.hybrid)];
    if let Some(p) = &f.hybrid_two_pass {
        paths.push(("hybrid 2-pass", p));
    }
    paths.push(("CPU reference", &f.cpu));
    paths.push(("draw everything", &f.everything));
    paths
        .into_iter()
        .map(|(name, p)| format!("  {name:<16} {}", p.breakdown.line()))
        .collect()
}

/// What the figures were measured on: two tables compare only beside it.
#[derive(Debug, Serialize)]
pub struct Machine {
    /// /proc/cpuinfo's model name.
    pub cpu: String,
    pub cpu_threads: usize,
    /// The adapter's name (llvmpipe's says its LLVM and vector width),
    /// driver and driver info.
    pub adapter: String,
    pub driver: String,
    pub backend: String,
    /// LP_NUM_THREADS where set (llvmpipe's rasteriser threads; it uses
    /// one per CPU thread otherwise).
    pub llvmpipe_threads: Option<String>,
    pub timestamps: bool,
}

impl Machine {
    pub fn here(gpu: &Gpu) -> Machine {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        let i = &gpu.adapter_info;
        Machine {
            cpu,
            cpu_threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            adapter: i.name.clone(),
            driver: format!("{} {}", i.driver, i.driver_info).trim().to_string(),
            backend: format!("{:?}", i.backend),
            llvmpipe_threads: std::env::var("LP_NUM_THREADS").ok(),
            timestamps: gpu.has_timestamps(),
        }
    }

    pub fn line(&self) -> String {
        format!(
            "{} ({} threads); {} ({}, {}); llvmpipe threads {}; GPU timestamps {}",
            self.cpu,
            self.cpu_threads,
            self.adapter,
            self.driver,
            self.backend,
            self.llvmpipe_threads.as_deref().unwrap_or("default"),
            if self.timestamps { "yes" } else { "no" }
        )
    }
}

/// `bench`: frame-time figures of the GPU, CPU-reference and
/// draw-everything paths.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Packs to measure (one per sample count); the first character of each.
    #[arg(long, required = true)]
    pack: Vec<std::path::PathBuf>,
    #[arg(long)]
    key: Option<std::path::PathBuf>,
    /// Timed frames per path and scene (after two warm-up frames).
    #[arg(long, default_value_t = 30)]
    frames: usize,
    /// Stop a path after this many seconds (at least three frames).
    #[arg(long, default_value_t = 8.0)]
    max_seconds: f32,
    #[arg(long, default_value_t = 1.0)]
    threshold: f32,
    /// The hybrid path draws splats at most this many pixels across
    /// with the compute rasteriser.
    #[arg(long, default_value_t = 3.0)]
    small: f32,
    /// Only the scenes whose name contains this (e.g. 1280x720).
    #[arg(long)]
    scenes: Option<String>,
    /// square, round, quad, triangle, gaussian or sphere.
    #[arg(long, default_value = "round")]
    shape: Shape,
    /// Also run the LOD controller at this rate (first pack).
    #[arg(long)]
    controller_fps: Option<f32>,
    /// The LOD controller run's picture size.
    #[arg(long, default_value = "1280x720")]
    controller_size: String,
    /// Write the figures as JSON here (the table goes to stdout).
    #[arg(long)]
    json: Option<std::path::PathBuf>,
}

impl BenchArgs {
    pub fn run(self) -> Result<()> {
        let packs = self
            .pack
            .iter()
            .map(|p| args::open_pack(p, self.key.as_deref()))
            .collect::<Result<Vec<_>>>()?;
        let (gpu, renderer) = offscreen::offscreen_gpu()?;
        let controller = self
            .controller_fps
            .map(|fps| Ok::<_, anyhow::Error>((fps, args::parse_size(&self.controller_size)?)))
            .transpose()?;
        run_command(
            &gpu,
            &renderer,
            &packs,
            &Settings {
                frames: self.frames,
                max_seconds: self.max_seconds,
                threshold_px: self.threshold,
                small_px: self.small,
                shape: self.shape,
            },
            self.scenes.as_deref(),
            controller,
            self.json.as_deref(),
        )
    }
}

/// `lianpu-player bench`: the scenes chosen by `filter` (all when `None`)
/// for the first character of each pack, the table on stdout, the LOD
/// controller at `controller` (rate, size) on the first pack, and the
/// figures as JSON at `json`. Packs are read before a sample is taken, so
/// paging in never lands inside a timed frame.
pub fn run_command(
    gpu: &Gpu,
    renderer: &Renderer,
    packs: &[LoadedPack],
    settings: &Settings,
    filter: Option<&str>,
    controller: Option<(f32, (u32, u32))>,
    json: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    use anyhow::Context;
    let machine = Machine::here(gpu);
    println!("lianpu-player bench on {}", machine.line());
    let chosen: Vec<Scene> = SCENES
        .iter()
        .filter(|s| filter.is_none_or(|f| s.name.contains(f)))
        .cloned()
        .collect();
    println!("{}", table_header());
    let mut all = Vec::new();
    let mut held = None;
    for (i, loaded) in packs.iter().enumerate() {
        let id = loaded.manifest.characters[0].id.clone();
        all.extend(run_scenes(
            gpu,
            renderer,
            loaded,
            &id,
            &chosen,
            settings,
            |f| {
                println!("{}", table_row(f));
                for line in breakdown_lines(f) {
                    println!("{line}");
                }
            },
        )?);
        if let (0, Some((fps, size))) = (i, controller) {
            held = Some(run_controller(
                gpu,
                renderer,
                loaded,
                &id,
                size,
                fps,
                (2.0, 6.0),
            )?);
        }
    }
    let held_60 = largest_holding(&all, 60.0);
    if held_60.is_empty() && !all.is_empty() {
        println!("no pack held 60 fps (p99 within 16.7 ms) on any path in these scenes");
    }
    for line in held_60 {
        println!("{line}");
    }
    if let Some(c) = &held {
        println!(
            "LOD controller at {} fps, {}x{}, {} samples: {} frames after {} s settling, {} misses ({:.1}%), median {:.1} ms, p99 {:.1} ms, {} splats, threshold {:.2} px; load halved: threshold {:.2} px",
            c.target_fps, c.width, c.height, c.samples, c.frames, c.settle_seconds,
            c.deadline_misses, c.miss_percent, c.median_ms, c.p99_ms, c.median_splats,
            c.threshold_held_px, c.threshold_after_drop_px
        );
    }
    if let Some(json) = json {
        let doc = serde_json::json!({
            "machine": machine,
            "adapter": gpu.adapter_info.name,
            "backend": format!("{:?}", gpu.adapter_info.backend),
            "scenes": all,
            "controller": held,
        });
        std::fs::write(json, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("cannot write {}", json.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(p99_ms: f32) -> PathFigures {
        PathFigures {
            frames: 10,
            median_ms: p99_ms / 2.0,
            p99_ms,
            splats: 1,
            breakdown: Breakdown::default(),
        }
    }

    fn scene(name: &str, samples: u32, gpu_p99: f32, hybrid_p99: f32) -> SceneFigures {
        SceneFigures {
            scene: name.into(),
            character: "c".into(),
            samples,
            nodes: samples,
            gpu: path(gpu_p99),
            hybrid: path(hybrid_p99),
            hybrid_small: 0,
            hybrid_way: "Packed64".into(),
            hybrid_two_pass: None,
            cpu: path(1000.0),
            everything: path(1000.0),
            cull_ratio: 0.0,
            covered_px: 1,
            splats_per_px: 1.0,
            gpu_memory: GpuMemory {
                tree: 0,
                splat_list: 0,
                frontiers: 0,
                other: 0,
                paint: 0,
                attachments: 0,
                total: 0,
            },
        }
    }

    #[test]
    fn the_largest_pack_within_the_interval_is_named_per_scene_and_path() {
        let all = [
            scene("a", 1_000, 10.0, 9.0),
            scene("a", 4_000, 16.0, 12.0),
            scene("a", 16_000, 30.0, 16.9),
            scene("b", 1_000, 20.0, 17.0),
        ];
        let lines = largest_holding(&all, 60.0);
        assert_eq!(
            lines,
            [
                "a, GPU path: 4000 samples hold 60 fps (p99 within 16.7 ms)",
                "a, hybrid: 4000 samples hold 60 fps (p99 within 16.7 ms)",
            ]
        );
    }
}
