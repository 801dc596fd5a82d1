//! Compiling one character: rig and identity -> regions -> samples ->
//! binding -> tree -> poses (with error figures) -> colours -> clips.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::time::Instant;

use glam::Vec3;
use lianpu_format::action_units::ACTION_UNITS;
use lianpu_format::features::{FeaturePoint, FeatureRegion, FeatureTable};
use lianpu_format::pack::{CharacterEntry, ClipEntry};
use serde::Serialize;

use crate::binding::{self, Binding, Frame};
use crate::error::{Result, SourceError};
use crate::eyes;
use crate::fap::{self, PoseDef};
use crate::hierarchy::{self, BuiltTree};
use crate::packing::Layout;
use crate::paint::{FaceGeometry, Schemes};
use crate::poses::PoseReport;
use crate::progress::Progress;
use crate::regions::{self, Regions};
use crate::rig::{weld, LoadOptions, Rig};
use crate::samples::{self, Sample};
use crate::sources::{check_id, CharacterSrc, ClipSrc, Text};
use crate::{blends, capture, clips, posed, poses};

/// Options that apply to every character of a build.
#[derive(Clone, Debug)]
pub struct Options {
    pub samples: Option<usize>,
    pub regions: usize,
    /// Deformation error (mm) above which a sample gets a residual.
    pub residual_threshold_mm: f32,
    /// Keep the mesh reference in `Internals` (every pose's positions and
    /// normals, 24 bytes a vertex: 0.64 MB a pose of the demo rig). Only
    /// the paint test and the benchmark draw it, so a build leaves it out.
    pub reference_mesh: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            samples: None,
            regions: 1500,
            residual_threshold_mm: 0.5,
            reference_mesh: false,
        }
    }
}

/// Rigs and their simplifications, loaded once per build.
#[derive(Default)]
pub struct RigCache {
    rigs: HashMap<(PathBuf, LoadOptions), Rc<Rig>>,
    #[allow(clippy::type_complexity)]
    regions: HashMap<(PathBuf, LoadOptions, usize, Vec<String>), Rc<Regions>>,
}

impl RigCache {
    fn rig(&mut self, path: &Path, opts: &LoadOptions) -> Result<Rc<Rig>> {
        let key = (
            path.canonicalize().unwrap_or_else(|_| path.to_owned()),
            opts.clone(),
        );
        if let Some(r) = self.rigs.get(&key) {
            return Ok(r.clone());
        }
        let rig = Rc::new(Rig::load(path, opts)?);
        if rig.dropped_degenerate > 0 {
            tracing::warn!(
                "{}: dropped {} triangles without area",
                path.display(),
                rig.dropped_degenerate
            );
        }
        for w in &rig.warnings {
            tracing::warn!("{}: {w}", path.display());
        }
        self.rigs.insert(key, rig.clone());
        Ok(rig)
    }

    fn regions(
        &mut self,
        path: &Path,
        opts: &LoadOptions,
        rig: &Rig,
        target: usize,
        poses: &[PoseDef],
    ) -> Rc<Regions> {
        let key = (
            path.canonicalize().unwrap_or_else(|_| path.to_owned()),
            opts.clone(),
            target,
            poses.iter().map(|p| p.name.clone()).collect::<Vec<_>>(),
        );
        self.regions
            .entry(key)
            .or_insert_with(|| {
                let base = rig.positions();
                let fields: Vec<Vec<Vec3>> = poses
                    .iter()
                    .map(|p| fap::displacement(rig, &base, p))
                    .collect();
                Rc::new(regions::choose_following(
                    rig,
                    target,
                    &fields,
                    regions::POSE_ATTRIBUTE_WEIGHT,
                ))
            })
            .clone()
    }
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
    /// Performance-capture takes among the clips.
    pub takes: Vec<capture::TakeReport>,
    /// Speech clips among them.
    pub speech: Vec<crate::speech::SpeechReport>,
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
    /// The rig's triangles painted and posed as the samples are, when
    /// `Options::reference_mesh` asked for them.
    pub reference: Option<crate::reference::ReferenceMesh>,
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

/// A character's sources, read and checked: everything a typo can break
/// (the files, the rig and its shapes, the poses, the schemes' pictures,
/// the clips), before any sampling.
pub struct Prepared {
    path: PathBuf,
    src: CharacterSrc,
    rig_path: PathBuf,
    load_opts: LoadOptions,
    rig: Rc<Rig>,
    pose_defs: Vec<PoseDef>,
    identity: Vec<(String, f32)>,
    schemes: Schemes,
    clips: Vec<PreparedClip>,
    takes: Vec<capture::TakeReport>,
    speech: Vec<crate::speech::SpeechReport>,
    started: Instant,
}

struct PreparedClip {
    id: String,
    name: lianpu_format::pack::Names,
    compiled: clips::CompiledClip,
}

impl Prepared {
    pub fn id(&self) -> &str {
        &self.src.id
    }

    pub fn has_scheme(&self, id: &str) -> bool {
        self.schemes.ids().any(|s| s == id)
    }

    pub fn has_clip(&self, id: &str) -> bool {
        self.clips.iter().any(|c| c.id == id)
    }
}

pub fn prepare(path: &Path, cache: &mut RigCache) -> Result<Prepared> {
    let started = Instant::now();
    let text = Text::read(path)?;
    let src: CharacterSrc = text.parse()?;
    check_id(&text, &src.id, "id")?;
    let rig_path = text.resolve(src.rig.get_ref());
    let load_opts = src.load_options(&text)?;
    let rig = cache.rig(&rig_path, &load_opts).map_err(|e| {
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
    if rig.targets.is_empty() {
        tracing::warn!(
            "{}: {} has no morph targets: only the neutral pose, eye turns and head rotation are available",
            path.display(),
            rig_path.display()
        );
    }
    let (pose_defs, unavailable) = match &src.poses {
        Some(p) => fap::load(&Text::read(&text.resolve(p.get_ref()))?, &rig)?,
        None => (Vec::new(), Vec::new()),
    };
    if !unavailable.is_empty() {
        tracing::warn!(
            "{}: {} of the poses need shapes this rig lacks and are left out",
            path.display(),
            unavailable.len()
        );
    }

    let mut identity = Vec::new();
    for (name, w) in &src.identity {
        if rig.target(name).is_none() || !w.get_ref().is_finite() {
            return text.err(
                w.span(),
                format!("identity.{name}"),
                format!(
                    "the rig has no shape {name:?}{}, or the weight is not a number",
                    rig.missing_shape_hint(name)
                ),
            );
        }
        identity.push((name.clone(), *w.get_ref()));
    }
    let has_uv = rig.vertices.iter().any(|v| v.uv != glam::Vec2::ZERO);
    let schemes = Schemes::check(&text, &src, has_uv)?;

    let layout = Layout::of(&src.id);
    // Clip scripts first: takes add the rig shapes they drive as poses,
    // which every clip's track then counts.
    let mut scripts = Vec::new();
    for c in &src.clips {
        let span = c.span();
        let c = c.get_ref();
        check_id(&text, &c.id, "clip id")?;
        if scripts
            .iter()
            .any(|(id, ..): &(String, _, _, _)| *id == c.id)
        {
            return text.err(span, format!("clip {:?}", c.id), "this id is used twice");
        }
        let script = Text::read(&text.resolve(&c.script))?;
        let clip: ClipSrc = script.parse()?;
        let take = capture::from_clip(&script, &clip)?;
        let speech = crate::speech::check(&script, &clip)?;
        scripts.push((c.id.clone(), script, clip, (take, speech)));
    }
    let mapping = capture::map_to_rig(&rig);
    let mut pose_defs = pose_defs;
    let mut shape_poses: Vec<String> = Vec::new();
    for (.., (take, _)) in &scripts {
        let Some((take, _)) = take else { continue };
        for (k, shapes) in &mapping.driven {
            if take.coefficients.iter().any(|w| w[*k].abs() >= 1e-4) {
                for sh in shapes {
                    if !shape_poses.contains(sh) {
                        shape_poses.push(sh.clone());
                    }
                }
            }
        }
    }
    let first_shape_pose = pose_defs.len();
    for (i, sh) in shape_poses.iter().enumerate() {
        let name = capture::shape_pose_name(sh, i);
        if pose_defs.iter().any(|p| p.name == name) {
            return Err(SourceError::new(
                path,
                "take",
                format!(
                    "a key pose is called {name:?}, the name a take gives the rig's shape {sh:?}"
                ),
            ));
        }
        pose_defs.push(PoseDef {
            name,
            category: lianpu_format::poses::PoseCategory::Other,
            shapes: vec![(sh.clone(), 1.0)],
            eyes: None,
        });
    }
    // Speech owns the mouth: a speech clip's own keys play their poses'
    // other shapes, as poses of their own.
    for (.., clip, (_, speech)) in &scripts {
        if speech.is_none() {
            continue;
        }
        for a in &clip.actions {
            let names: Vec<String> = match a.get_ref().pose.as_ref().map(|p| p.get_ref()) {
                None => Vec::new(),
                Some(crate::sources::PoseRef::One(n)) => vec![n.clone()],
                Some(crate::sources::PoseRef::Blend(m)) => m.keys().cloned().collect(),
            };
            for n in names {
                if let Some(above) = pose_defs
                    .iter()
                    .position(|p| p.name == n)
                    .and_then(|i| crate::speech::above_mouth(&pose_defs[i], i))
                {
                    if !pose_defs.iter().any(|p| p.name == above.name) {
                        pose_defs.push(above);
                    }
                }
            }
        }
    }
    let pose_names: Vec<String> = pose_defs.iter().map(|p| p.name.clone()).collect();
    let mut clips = Vec::new();
    let mut takes = Vec::new();
    let mut speech_reports = Vec::new();
    for ((id, script, clip, (take, speech)), c) in scripts.into_iter().zip(&src.clips) {
        let audio_in_pack = layout.audio(&id);
        let compiled = match (take, speech) {
            (_, Some(speech)) => {
                let poses = crate::speech::viseme_poses(&script, &speech, &pose_names)?;
                let keys = if clip.actions.is_empty() {
                    None
                } else {
                    let track =
                        clips::compile(&script, &clip, &pose_names, &unavailable, "")?.track;
                    Some(crate::speech::Expression::of(track, &pose_defs))
                };
                let gap = lip_gap(&rig, &identity, &pose_defs);
                let library = crate::speech::Library {
                    visemes: poses,
                    count: pose_names.len() as u32,
                    lip_gap_mm: gap.as_ref().map(|g| g as &crate::speech::LipGap<'_>),
                };
                let spoken = crate::speech::compile(
                    &id,
                    &script,
                    &speech,
                    &library,
                    keys.as_ref(),
                    &audio_in_pack,
                )?;
                speech_reports.push(spoken.report);
                clips::CompiledClip {
                    track: spoken.track,
                    audio: Some(spoken.audio),
                }
            }
            (None, None) => {
                clips::compile(&script, &clip, &pose_names, &unavailable, &audio_in_pack)?
            }
            (Some((take, opts)), None) => {
                let audio = clips::read_audio(&script, &clip)?;
                let captions: Vec<capture::TimedCaption> = clip
                    .captions
                    .iter()
                    .map(|c| capture::TimedCaption {
                        at_ms: (c.get_ref().at.max(0.0) * 1000.0).round() as u32,
                        zh: c.get_ref().zh.clone(),
                        en: c.get_ref().en.clone(),
                    })
                    .collect();
                let pose_of = |sh: &str| {
                    (first_shape_pose + shape_poses.iter().position(|s| s == sh).unwrap_or(0))
                        as u16
                };
                let (track, report) = capture::compile(
                    &id,
                    &take,
                    &mapping,
                    &rig,
                    &pose_of,
                    pose_names.len() as u32,
                    &opts,
                    &captions,
                    if audio.is_some() { &audio_in_pack } else { "" },
                );
                if !report.unmapped.is_empty() {
                    tracing::warn!(
                        "{}: the rig has no shape for {} of the take's coefficients: {}",
                        script.path.display(),
                        report.unmapped.len(),
                        report.unmapped.join(", ")
                    );
                }
                takes.push(report);
                clips::CompiledClip { track, audio }
            }
        };
        let audio_ms = compiled.audio.as_ref().map_or(0, |a| a.2);
        let duration = compiled.track.duration_ms();
        if audio_ms > 0 && audio_ms.abs_diff(duration) > 1000 {
            tracing::warn!(
                "{}: the actions last {duration} ms but the audio lasts {audio_ms} ms",
                script.path.display()
            );
        }
        clips.push(PreparedClip {
            id,
            name: (&c.get_ref().name).into(),
            compiled,
        });
    }
    Ok(Prepared {
        path: path.to_owned(),
        src,
        rig_path,
        load_opts,
        rig,
        pose_defs,
        identity,
        schemes,
        clips,
        takes,
        speech: speech_reports,
        started,
    })
}

/// The gap between the lips (mm) of a pose state: how far the 68
/// landmarks' upper inner lip middle (62) is above the lower (66), 0
/// where they meet or press; where the rig has the landmarks (Y up).
fn lip_gap<'a>(
    rig: &'a Rig,
    identity: &'a [(String, f32)],
    poses: &'a [PoseDef],
) -> Option<impl Fn(&[(u16, f32)]) -> f32 + 'a> {
    if rig.landmarks.len() != 68 {
        return None;
    }
    let (upper, lower) = (rig.landmarks[62] as usize, rig.landmarks[66] as usize);
    // Two vertices, not the whole mesh (Rig::morphed): this runs for every
    // frame a closure is measured at.
    Some(move |weights: &[(u16, f32)]| {
        let at = |v: usize| {
            let mut p = rig.vertices[v].position;
            let mut add = |shape: &str, w: f32| {
                if let Some(d) = rig.target(shape) {
                    p += d[v] * w;
                }
            };
            for (shape, w) in identity {
                add(shape, *w);
            }
            for (pose, w) in weights {
                for (shape, sw) in poses.get(*pose as usize).map_or(&[][..], |d| &d.shapes[..]) {
                    add(shape, sw * w);
                }
            }
            p
        };
        // Vertical, not the distance: closing lips press past each other
        // and roll inwards, which moves these vertices apart in depth.
        (at(upper).y - at(lower).y).max(0.0) / crate::rig::UNITS_PER_MM
    })
}

pub fn compile(
    prepared: Prepared,
    opts: &Options,
    cache: &mut RigCache,
    progress: &Progress,
) -> Result<Compiled> {
    let Prepared {
        path,
        src,
        rig_path,
        load_opts,
        rig,
        pose_defs,
        identity,
        schemes,
        clips: prepared_clips,
        takes,
        speech,
        started,
    } = prepared;
    let path = path.as_path();
    let neutral = rig.morphed(&rig.positions(), &identity, path, "identity")?;
    let normals = vertex_normals(&rig, &neutral);

    let regions = cache.regions(
        &rig_path,
        &load_opts,
        &rig,
        src.regions.unwrap_or(opts.regions),
        &pose_defs,
    );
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
    // The cornea is clear: its samples (about 1% of a face's) would hide
    // the iris. Left out after sampling, so that the rest are the samples
    // the surface would have had anyway.
    let eyes = eyes::find(&rig, &neutral);
    let samples: Vec<Sample> = samples::generate(&rig, &neutral, &normals, target)
        .into_iter()
        .filter(|s| {
            let t = rig.triangles[s.triangle as usize];
            let v = rig.vertices[t[0] as usize];
            let cornea = |e: &eyes::Eye| {
                t.iter()
                    .all(|&i| e.is_cornea(v.surface, neutral[i as usize]))
            };
            !eyes::of(&eyes, v.part).is_some_and(cornea)
        })
        .collect();

    progress.counted(
        &format!("{}: binding samples", src.id),
        samples.len() as u64,
    );
    let bind_start = Instant::now();
    let posed = posed::pose_shapes(&rig, &neutral, &regions, &pose_defs);
    let (bindings, unbound_inside) =
        binding::bind(&rig, &regions, &frames, &samples, &posed, progress)
            .map_err(|m| SourceError::new(&rig_path, "binding", m))?;
    let bind_seconds = bind_start.elapsed().as_secs_f64();

    progress.step(&format!("{}: building the tree", src.id));
    let tree = hierarchy::build(&frames, &units, &samples, &bindings)
        .map_err(|m| SourceError::new(path, "tree", m))?;

    progress.step(&format!("{}: compiling {} poses", src.id, pose_defs.len()));
    let (library, pose_reports) = poses::compile_poses(
        &rig,
        &regions,
        &units,
        &samples,
        &bindings,
        &tree,
        &pose_defs,
        &posed,
        opts.residual_threshold_mm,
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

    let layout = Layout::of(&src.id);
    let mut files = vec![
        (layout.tree(), tree.data.encode()),
        (layout.features(), features.encode()),
        (layout.poses(), library.encode()),
    ];

    progress.step(&format!(
        "{}: painting {} schemes",
        src.id,
        src.schemes.len()
    ));
    let face = FaceGeometry {
        rig: &rig,
        neutral: &neutral,
        eyes: &eyes,
    };
    let (entries, paint_frames) = schemes.paint(&face, &samples, &tree, &layout, &mut files);
    let reference = opts.reference_mesh.then(|| {
        let pose_names: Vec<String> = pose_defs.iter().map(|p| p.name.clone()).collect();
        crate::reference::build(&rig, &neutral, &eyes, &schemes, &posed, &pose_names)
    });
    let schemes = entries;

    let mut clip_entries = Vec::new();
    let mut tracks = Vec::new();
    for c in prepared_clips {
        let track_path = layout.clip(&c.id);
        let audio_ms = c.compiled.audio.as_ref().map_or(0, |a| a.2);
        clip_entries.push(ClipEntry {
            id: c.id.clone(),
            name: c.name,
            track: track_path.clone(),
            audio: c.compiled.track.audio.clone(),
            duration_ms: c.compiled.track.duration_ms(),
            audio_ms,
        });
        files.push((track_path, c.compiled.track.encode()));
        if let Some((_, bytes, _)) = c.compiled.audio {
            files.push((layout.audio(&c.id), bytes));
        }
        tracks.push(c.compiled.track);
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
        paint_frames,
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
        takes,
        speech,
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
            units_per_mm: crate::rig::UNITS_PER_MM,
            reference,
        },
    })
}
