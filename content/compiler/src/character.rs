//! Compiling one character: rig and identity -> regions -> samples ->
//! binding -> tree -> poses (with error figures) -> colours -> clips.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::time::Instant;

use glam::Vec3;
use lianpu_format::action_units::ACTION_UNITS;
use lianpu_format::features::{FeaturePoint, FeatureRegion, FeatureTable, Part};
use lianpu_format::pack::{CharacterEntry, ClipEntry, SchemeEntry};
use lianpu_format::poses::{Displacement, Pose, PoseLibrary, Residual};
use serde::Serialize;

use crate::binding::{Binder, Binding, Frame};
use crate::error::{Result, SourceError};
use crate::fap::{self, PoseDef};
use crate::hierarchy::{self, BuiltTree};
use crate::paint::Painter;
use crate::regions::{self, Regions};
use crate::rig::{weld, Rig};
use crate::samples::{self, Sample};
use crate::sources::{CharacterSrc, Text};
use crate::{blends, clips, Progress};

/// Options that apply to every character of a build.
#[derive(Clone, Debug)]
pub struct Options {
    pub samples: Option<usize>,
    pub regions: usize,
    /// Deformation error (mm) above which a sample gets a residual.
    pub residual_threshold_mm: f32,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            samples: None,
            regions: 1500,
            residual_threshold_mm: 0.5,
        }
    }
}

/// Rigs and their simplifications, loaded once per build.
#[derive(Default)]
pub struct RigCache {
    rigs: HashMap<PathBuf, Rc<Rig>>,
    regions: HashMap<(PathBuf, usize), Rc<Regions>>,
}

impl RigCache {
    fn rig(&mut self, path: &Path) -> Result<Rc<Rig>> {
        let key = path.canonicalize().unwrap_or_else(|_| path.to_owned());
        if let Some(r) = self.rigs.get(&key) {
            return Ok(r.clone());
        }
        let rig = Rc::new(Rig::load(path)?);
        if rig.dropped_degenerate > 0 {
            tracing::warn!(
                "{}: dropped {} triangles without area",
                path.display(),
                rig.dropped_degenerate
            );
        }
        self.rigs.insert(key, rig.clone());
        Ok(rig)
    }

    fn regions(&mut self, path: &Path, rig: &Rig, target: usize) -> Rc<Regions> {
        let key = (
            path.canonicalize().unwrap_or_else(|_| path.to_owned()),
            target,
        );
        self.regions
            .entry(key)
            .or_insert_with(|| Rc::new(regions::choose(rig, target)))
            .clone()
    }
}

#[derive(Serialize, Clone, Debug)]
pub struct PoseReport {
    pub name: String,
    pub category: &'static str,
    pub moves: Vec<&'static str>,
    pub max_error_mm: f32,
    /// The largest error on the visible skin alone.
    pub max_skin_error_mm: f32,
    pub rms_error_mm: f32,
    pub residuals: usize,
    pub max_error_with_residuals_mm: f32,
}

#[derive(Serialize, Clone, Debug)]
pub struct CharacterReport {
    pub id: String,
    pub points: usize,
    pub regions: usize,
    pub samples: usize,
    pub nodes: usize,
    pub levels: usize,
    pub unbound_inside: usize,
    pub poses: Vec<PoseReport>,
    /// The deformation error in blends (residuals applied).
    pub blends: crate::blends::BlendReport,
    pub seconds: f64,
    pub bind_seconds: f64,
}

pub struct Compiled {
    pub entry: CharacterEntry,
    pub files: Vec<(String, Vec<u8>)>,
    pub report: CharacterReport,
    pub internals: Internals,
}

/// What the compiler knew that the pack does not say: the exact samples,
/// for the invariant tests and the benchmark.
pub struct Internals {
    pub samples: Vec<Sample>,
    pub bindings: Vec<Binding>,
    pub tree: BuiltTree,
    pub units_per_mm: f32,
}

/// Area-weighted vertex normals, shared across vertices welded together so
/// that UV seams do not show in the lighting.
pub fn vertex_normals(rig: &Rig, pos: &[Vec3]) -> Vec<Vec3> {
    let w = weld(&rig.vertices);
    let mut acc = vec![Vec3::ZERO; pos.len()];
    for t in &rig.triangles {
        let [a, b, c] = t.map(|i| pos[i as usize]);
        let n = (b - a).cross(c - a);
        for &i in t {
            acc[w[i as usize] as usize] += n;
        }
    }
    (0..pos.len())
        .map(|i| acc[w[i] as usize].normalize_or_zero())
        .collect()
}

pub fn compile(
    path: &Path,
    opts: &Options,
    cache: &mut RigCache,
    progress: &Progress,
) -> Result<Compiled> {
    let started = Instant::now();
    let text = Text::read(path)?;
    let src: CharacterSrc = text.parse()?;
    check_id(&text, &src.id, "id")?;
    let rig_path = text.resolve(src.rig.get_ref());
    let rig = cache.rig(&rig_path).map_err(|e| {
        if e.file == rig_path {
            e
        } else {
            SourceError::at(
                &text.path,
                &text.text,
                src.rig.span().start,
                "key rig",
                e.to_string(),
            )
        }
    })?;
    let has_rig = !rig.targets.is_empty();
    if !has_rig {
        tracing::warn!(
            "{}: {} has no morph targets: only the neutral pose and head rotation are available",
            path.display(),
            rig_path.display()
        );
    }
    let poses_text = Text::read(&text.resolve(src.poses.get_ref()))?;
    let pose_defs = fap::load(&poses_text, &rig)?;

    let mut identity = Vec::new();
    for (name, w) in &src.identity {
        if rig.target(name).is_none() || !w.get_ref().is_finite() {
            return text.err(
                w.span(),
                format!("identity.{name}"),
                format!(
                    "the rig has no shape {name:?}{}, or the weight is not a number",
                    crate::error::suggest(name, rig.target_names())
                ),
            );
        }
        identity.push((name.clone(), *w.get_ref()));
    }
    let neutral = rig.morphed(&rig.positions(), &identity, path, "identity")?;
    let normals = vertex_normals(&rig, &neutral);

    let regions = cache.regions(&rig_path, &rig, src.regions.unwrap_or(opts.regions));
    let units = regions::assign_units(&rig, &regions, &neutral);
    let frames: Vec<Frame> = regions
        .regions
        .iter()
        .map(|(t, _)| {
            let [a, b, c] = t.map(|p| neutral[regions.points[p as usize] as usize]);
            Frame::new(a, b, c)
        })
        .collect();

    let target = opts.samples.or(src.samples).unwrap_or(100_000);
    progress.step(&format!("{}: sampling {target} points", src.id));
    let samples = samples::generate(&rig, &neutral, &normals, target);

    progress.counted(
        &format!("{}: binding samples", src.id),
        samples.len() as u64,
    );
    let bind_start = Instant::now();
    let posed = pose_shapes(&rig, &neutral, &regions, &pose_defs);
    let (bindings, unbound_inside) = bind(&rig, &regions, &frames, &samples, &posed, progress)
        .map_err(|m| SourceError::new(&rig_path, "binding", m))?;
    let bind_seconds = bind_start.elapsed().as_secs_f64();

    progress.step(&format!("{}: building the tree", src.id));
    let tree = hierarchy::build(&frames, &units, &samples, &bindings)
        .map_err(|m| SourceError::new(path, "tree", m))?;

    progress.step(&format!("{}: compiling {} poses", src.id, pose_defs.len()));
    let (library, pose_reports) = compile_poses(
        &rig, &regions, &units, &samples, &bindings, &tree, &pose_defs, &posed, opts,
    );

    let features = FeatureTable {
        points: regions
            .points
            .iter()
            .map(|&v| FeaturePoint {
                position: neutral[v as usize].to_array(),
                normal: normals[v as usize].to_array(),
            })
            .collect(),
        regions: regions
            .regions
            .iter()
            .zip(&units)
            .map(|(&(t, part), &u)| FeatureRegion {
                points: t.map(|p| p as u16),
                action_unit: u,
                part,
            })
            .collect(),
        action_units: ACTION_UNITS.iter().map(|s| s.to_string()).collect(),
    };

    let dir = format!("characters/{}", src.id);
    let mut files = vec![
        (format!("{dir}/tree.lpst"), tree.data.encode()),
        (format!("{dir}/features.lpft"), features.encode()),
        (format!("{dir}/poses.lppl"), library.encode()),
    ];

    progress.step(&format!(
        "{}: painting {} schemes",
        src.id,
        src.schemes.len()
    ));
    let schemes = paint_schemes(
        &text, &src, &rig, &neutral, &samples, &tree, &dir, &mut files,
    )?;

    let pose_names: Vec<String> = pose_defs.iter().map(|p| p.name.clone()).collect();
    let mut clip_entries = Vec::new();
    let mut tracks = Vec::new();
    for c in &src.clips {
        let span = c.span();
        let c = c.get_ref();
        check_id(&text, &c.id, "clip id")?;
        if clip_entries.iter().any(|e: &ClipEntry| e.id == c.id) {
            return text.err(span, format!("clip {:?}", c.id), "this id is used twice");
        }
        let script = Text::read(&text.resolve(&c.script))?;
        let audio_path = format!("{dir}/audio/{}.wav", c.id);
        let compiled = clips::compile(&script, &pose_names, &audio_path)?;
        let track_path = format!("{dir}/clips/{}.lptk", c.id);
        let audio_ms = compiled.audio.as_ref().map_or(0, |a| a.2);
        let duration = compiled.track.duration_ms();
        if audio_ms > 0 && audio_ms.abs_diff(duration) > 1000 {
            tracing::warn!(
                "{}: the actions last {duration} ms but the audio lasts {audio_ms} ms",
                script.path.display()
            );
        }
        clip_entries.push(ClipEntry {
            id: c.id.clone(),
            name: (&c.name).into(),
            track: track_path.clone(),
            audio: compiled.track.audio.clone(),
            duration_ms: duration,
            audio_ms,
        });
        files.push((track_path, compiled.track.encode()));
        tracks.push(compiled.track.clone());
        if let Some((_, bytes, _)) = compiled.audio {
            files.push((audio_path, bytes));
        }
    }

    progress.step(&format!("{}: measuring blends", src.id));
    let blends = blends::measure(
        &rig,
        &neutral,
        &features,
        &library,
        &posed,
        &samples,
        &bindings,
        &tree,
        &blends::blends_to_measure(&tracks, library.poses.len(), 100, 100),
    );
    let h = &tree.data;
    let entry = CharacterEntry {
        id: src.id.clone(),
        name: (&src.name).into(),
        role: src.role.clone(),
        tree: files[0].0.clone(),
        features: files[1].0.clone(),
        poses: files[2].0.clone(),
        nodes: h.nodes.len() as u32,
        samples: samples.len() as u32,
        levels: h.level_starts.len() as u32,
        schemes,
        clips: clip_entries,
    };
    let report = CharacterReport {
        id: src.id.clone(),
        points: regions.points.len(),
        regions: regions.regions.len(),
        samples: samples.len(),
        nodes: h.nodes.len(),
        levels: h.level_starts.len(),
        unbound_inside,
        poses: pose_reports,
        blends,
        seconds: started.elapsed().as_secs_f64(),
        bind_seconds,
    };
    Ok(Compiled {
        entry,
        files,
        report,
        internals: Internals {
            samples,
            bindings,
            tree,
            units_per_mm: rig.units_per_mm,
        },
    })
}

pub fn check_id(text: &Text, id: &str, key: &str) -> Result<()> {
    if id.is_empty()
        || id.len() > 40
        || !id
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
    {
        return Err(SourceError::new(
            &text.path,
            format!("key {key}"),
            format!("{id:?} must be 1 to 40 lower-case letters, digits or hyphens"),
        ));
    }
    Ok(())
}

/// Binds each sample to a region of its own part. Of the nearby candidate
/// regions it takes the one whose affine map best follows the sample's true
/// motion over all key poses (squared error summed); without poses, the
/// design's rule: the nearest region the sample projects inside. Returns the
/// bindings and how many samples project outside their region.
fn bind(
    rig: &Rig,
    regions: &Regions,
    frames: &[Frame],
    samples: &[Sample],
    posed: &[PosedShape],
    progress: &Progress,
) -> std::result::Result<(Vec<Binding>, usize), String> {
    let mut binders: HashMap<Part, Binder> = HashMap::new();
    for part in Part::ALL {
        let list: Vec<(u32, Frame)> = regions
            .regions
            .iter()
            .enumerate()
            .filter(|(_, r)| r.1 == part)
            .map(|(i, _)| (i as u32, frames[i]))
            .collect();
        if !list.is_empty() {
            binders.insert(part, Binder::new(list));
        }
    }
    let slack = 5.0 * rig.units_per_mm;
    let mut out = Vec::with_capacity(samples.len());
    let mut outside = 0;
    for (i, s) in samples.iter().enumerate() {
        if i % 4096 == 4095 {
            progress.advance(4096);
        }
        let part = rig.vertices[rig.triangles[s.triangle as usize][0] as usize].part;
        let candidates = binders
            .get(&part)
            .map(|b| b.candidates(s.position, 8, slack))
            .unwrap_or_default();
        let score = |b: &Binding| -> f32 {
            posed
                .iter()
                .map(|p| {
                    p.frames[b.region as usize]
                        .to_model(b.local)
                        .distance_squared(samples::position_on(rig, &p.positions, s))
                })
                .sum()
        };
        let best = candidates
            .iter()
            .map(|b| (score(b), b))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, b)| *b)
            .ok_or_else(|| {
                format!(
                    "sample {i} on {} has no feature region near enough to bind to",
                    part.name()
                )
            })?;
        let l = best.local;
        if l.x < -1e-4 || l.y < -1e-4 || l.x + l.y > 1.0 + 1e-4 {
            outside += 1;
        }
        out.push(best);
    }
    Ok((out, outside))
}

/// A key pose applied to the whole rig: vertex positions and region frames.
pub struct PosedShape {
    pub displacement: Vec<Vec3>,
    pub positions: Vec<Vec3>,
    pub frames: Vec<Frame>,
}

fn pose_shapes(
    rig: &Rig,
    neutral: &[Vec3],
    regions: &Regions,
    defs: &[PoseDef],
) -> Vec<PosedShape> {
    defs.iter()
        .map(|def| {
            let d = fap::displacement(rig, neutral, def);
            let positions: Vec<Vec3> = neutral.iter().zip(&d).map(|(p, q)| *p + *q).collect();
            let frames = regions
                .regions
                .iter()
                .map(|(t, _)| {
                    let [a, b, c] = t.map(|p| positions[regions.points[p as usize] as usize]);
                    Frame::new(a, b, c)
                })
                .collect();
            PosedShape {
                displacement: d,
                positions,
                frames,
            }
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn compile_poses(
    rig: &Rig,
    regions: &Regions,
    units: &[u8],
    samples: &[Sample],
    bindings: &[Binding],
    tree: &BuiltTree,
    defs: &[PoseDef],
    shapes: &[PosedShape],
    opts: &Options,
) -> (PoseLibrary, Vec<PoseReport>) {
    let mm = 1.0 / rig.units_per_mm;
    // A unit counts as moved where a region corner moves half a millimetre.
    let moved_units_threshold = 0.5 * rig.units_per_mm;
    struct Raw {
        disp: Vec<Displacement>,
        mask: u32,
        res: Vec<(u32, Vec3)>,
        report: PoseReport,
    }
    let mut raws = Vec::new();
    for (def, shape) in defs.iter().zip(shapes) {
        let posed = &shape.positions;
        let d = &shape.displacement;
        let disp: Vec<Displacement> = regions
            .points
            .iter()
            .enumerate()
            .filter_map(|(i, &v)| {
                let x = d[v as usize];
                (x.length() > 1e-6).then(|| Displacement {
                    point: i as u32,
                    delta: x.to_array(),
                })
            })
            .collect();
        let mut mask = 0u32;
        for (r, (t, _)) in regions.regions.iter().enumerate() {
            if t.iter()
                .any(|&p| d[regions.points[p as usize] as usize].length() > moved_units_threshold)
            {
                mask |= 1 << units[r];
            }
        }
        let posed_frames = &shape.frames;
        let (mut max, mut max_skin, mut sum2) = (0.0f32, 0.0f32, 0.0f64);
        let mut res = Vec::new();
        for (si, (s, b)) in samples.iter().zip(bindings).enumerate() {
            let truth = samples::position_on(rig, posed, s);
            let f = &posed_frames[b.region as usize];
            let err = f.to_model(b.local).distance(truth) * mm;
            max = max.max(err);
            if rig.vertices[rig.triangles[s.triangle as usize][0] as usize].part == Part::Skin {
                max_skin = max_skin.max(err);
            }
            sum2 += (err as f64).powi(2);
            if err > opts.residual_threshold_mm {
                let node = tree.node_of_sample[si];
                res.push((node, f.to_local(truth) - b.local));
            }
        }
        raws.push(Raw {
            disp,
            mask,
            res,
            report: PoseReport {
                name: def.name.clone(),
                category: def.category.name(),
                moves: lianpu_format::action_units::names_in_mask(mask),
                max_error_mm: max,
                max_skin_error_mm: max_skin,
                rms_error_mm: (sum2 / samples.len().max(1) as f64).sqrt() as f32,
                residuals: 0,
                max_error_with_residuals_mm: max,
            },
        });
    }
    let d_max = raws
        .iter()
        .flat_map(|r| r.res.iter().map(|x| x.1.z.abs()))
        .fold(0.0f32, f32::max);
    let ab_max = raws
        .iter()
        .flat_map(|r| r.res.iter().map(|x| x.1.x.abs().max(x.1.y.abs())))
        .fold(0.0f32, f32::max);
    let residual_d_scale = (d_max * 1.01 / 32767.0).max(1e-7);
    let residual_ab_scale = (ab_max * 1.01 / 32767.0).max(1e-7);
    let mut poses = Vec::new();
    let mut reports = Vec::new();
    for ((raw, def), shape) in raws.into_iter().zip(defs).zip(shapes) {
        let mut residuals: Vec<Residual> = raw
            .res
            .iter()
            .map(|&(node, delta)| Residual {
                node,
                d_alpha: (delta.x / residual_ab_scale)
                    .round()
                    .clamp(-32767.0, 32767.0) as i16,
                d_beta: (delta.y / residual_ab_scale)
                    .round()
                    .clamp(-32767.0, 32767.0) as i16,
                d_d: (delta.z / residual_d_scale)
                    .round()
                    .clamp(-32767.0, 32767.0) as i16,
            })
            .collect();
        residuals.sort_by_key(|r| r.node);
        let mut report = raw.report;
        report.residuals = residuals.len();
        if !residuals.is_empty() {
            report.max_error_with_residuals_mm = residual_error(
                rig,
                samples,
                bindings,
                tree,
                shape,
                &residuals,
                [residual_ab_scale, residual_d_scale],
            );
        }
        reports.push(report);
        poses.push(Pose {
            name: def.name.clone(),
            category: def.category,
            action_units: raw.mask,
            displacements: raw.disp,
            residuals,
        });
    }
    let library = PoseLibrary {
        point_count: regions.points.len() as u32,
        node_count: tree.data.nodes.len() as u32,
        residual_ab_scale,
        residual_d_scale,
        poses,
    };
    (library, reports)
}

/// The largest remaining error (mm) once quantised residuals are applied.
#[allow(clippy::too_many_arguments)]
fn residual_error(
    rig: &Rig,
    samples: &[Sample],
    bindings: &[Binding],
    tree: &BuiltTree,
    shape: &PosedShape,
    residuals: &[Residual],
    [ab_scale, d_scale]: [f32; 2],
) -> f32 {
    let mut max = 0.0f32;
    for r in residuals {
        let Some(s) = tree.sample_of_node[r.node as usize] else {
            continue;
        };
        let (sample, b) = (&samples[s as usize], &bindings[s as usize]);
        let f = &shape.frames[b.region as usize];
        let local = b.local
            + Vec3::new(
                r.d_alpha as f32 * ab_scale,
                r.d_beta as f32 * ab_scale,
                r.d_d as f32 * d_scale,
            );
        max = max.max(
            f.to_model(local)
                .distance(samples::position_on(rig, &shape.positions, sample))
                / rig.units_per_mm,
        );
    }
    max
}

#[allow(clippy::too_many_arguments)]
fn paint_schemes(
    text: &Text,
    src: &CharacterSrc,
    rig: &Rig,
    neutral: &[Vec3],
    samples: &[Sample],
    tree: &BuiltTree,
    dir: &str,
    files: &mut Vec<(String, Vec<u8>)>,
) -> Result<Vec<SchemeEntry>> {
    if src.schemes.is_empty() {
        return Err(SourceError::new(
            &text.path,
            "scheme",
            "a character needs at least one [[scheme]]",
        ));
    }
    let has_uv = rig.vertices.iter().any(|v| v.uv != glam::Vec2::ZERO);
    let mut base: HashMap<String, Vec<[u8; 3]>> = HashMap::new();
    let mut entries = Vec::new();
    // Base schemes first, so a split may name any of them.
    for pass in [false, true] {
        for s in &src.schemes {
            let span = s.span();
            let sc = s.get_ref();
            if sc.split.is_some() != pass {
                continue;
            }
            check_id(text, &sc.id, "scheme id")?;
            if entries.iter().any(|e: &SchemeEntry| e.id == sc.id) {
                return text.err(span, format!("scheme {:?}", sc.id), "this id is used twice");
            }
            let colours: Vec<[u8; 3]> = match &sc.split {
                None => {
                    let painter = Painter::new(sc, text, span, has_uv)?;
                    samples
                        .iter()
                        .map(|s| {
                            let v = rig.vertices[rig.triangles[s.triangle as usize][0] as usize];
                            painter.colour(v.surface, s.uv)
                        })
                        .collect()
                }
                Some([l, r]) => {
                    let (Some(left), Some(right)) = (base.get(l), base.get(r)) else {
                        return text.err(span, format!("scheme {:?}, key split", sc.id), format!("both halves must name schemes of this character without a split of their own; have {:?}", base.keys().collect::<std::collections::BTreeSet<_>>()));
                    };
                    samples
                        .iter()
                        .enumerate()
                        .map(|(i, s)| {
                            if samples::position_on(rig, neutral, s).x >= 0.0 {
                                left[i]
                            } else {
                                right[i]
                            }
                        })
                        .collect()
                }
            };
            let column = node_colours(tree, &colours);
            let file = format!("{dir}/schemes/{}.lpcs", sc.id);
            files.push((
                file.clone(),
                lianpu_format::colours::encode(tree.data.tree_id, &column),
            ));
            entries.push(SchemeEntry {
                id: sc.id.clone(),
                name: (&sc.name).into(),
                file,
                split: sc.split.clone(),
            });
            base.insert(sc.id.clone(), colours);
        }
    }
    // Keep the author's order in the manifest.
    entries.sort_by_key(|e| src.schemes.iter().position(|s| s.get_ref().id == e.id));
    Ok(entries)
}

/// Leaf colours from the samples; inner nodes the mean of their leaves.
fn node_colours(tree: &BuiltTree, sample_colours: &[[u8; 3]]) -> Vec<[u8; 4]> {
    let n = tree.parent.len();
    let mut sum = vec![[0u64; 3]; n];
    for i in (0..n).rev() {
        if let Some(s) = tree.sample_of_node[i] {
            let c = sample_colours[s as usize];
            sum[i] = [c[0] as u64, c[1] as u64, c[2] as u64];
        }
        if i > 0 {
            let (p, child) = (tree.parent[i] as usize, sum[i]);
            for (acc, c) in sum[p].iter_mut().zip(child) {
                *acc += c;
            }
        }
    }
    (0..n)
        .map(|i| {
            let l = tree.leaves[i].max(1) as u64;
            [
                (sum[i][0] / l) as u8,
                (sum[i][1] / l) as u8,
                (sum[i][2] / l) as u8,
                255,
            ]
        })
        .collect()
}
