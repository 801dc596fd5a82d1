//! `inspect` and `verify`: a human (or JSON) summary of a pack.

use lianpu_format::action_units::names_in_mask;
use lianpu_format::pack::{CharacterParts, Pack, PackError};
use lianpu_format::track::Track;
use lianpu_format::tree::NodeKind;
use serde::Serialize;

#[derive(Serialize)]
pub struct PackSummary {
    pub name: String,
    pub version: String,
    pub sequence: u64,
    pub created: String,
    pub compiler: String,
    pub signed: bool,
    /// What a signature of this pack must carry as its trusted comment
    /// (`minisign -S ... -t`).
    pub trusted_comment: String,
    pub bytes: usize,
    pub characters: Vec<CharacterSummary>,
    pub attract: Vec<String>,
}

#[derive(Serialize)]
pub struct CharacterSummary {
    pub id: String,
    pub name_zh: String,
    pub name_en: String,
    pub role: String,
    pub feature_points: usize,
    pub feature_regions: usize,
    pub samples: u32,
    pub nodes: u32,
    pub cluster_nodes: u32,
    pub region_nodes: u32,
    pub depth: usize,
    pub tree_bytes: usize,
    pub bytes_per_node_geometry: f64,
    pub bytes_per_node_per_scheme: f64,
    /// The pose library's file, and the part of it that residuals take.
    pub pose_library_bytes: usize,
    pub residual_bytes: usize,
    /// The largest sample radius over its region's spacing, and inner
    /// radius over its children's sphere (FORMAT.md, "Reach").
    pub leaf_reach: f32,
    pub area_reach: f32,
    pub inner_reach: f32,
    pub schemes: Vec<String>,
    pub poses: Vec<PoseSummary>,
    pub clips: Vec<ClipSummary>,
}

#[derive(Serialize)]
pub struct PoseSummary {
    pub name: String,
    pub category: &'static str,
    pub displaced_points: usize,
    pub residuals: usize,
    pub moves: Vec<&'static str>,
}

#[derive(Serialize)]
pub struct ClipSummary {
    pub id: String,
    pub name_en: String,
    pub keys: usize,
    pub duration_ms: u32,
    pub audio_ms: u32,
}

pub fn summarise(bytes: &[u8]) -> Result<PackSummary, PackError> {
    let pack = Pack::open(bytes)?;
    pack.validate_contents()?;
    let m = &pack.manifest;
    let file = |p: &str| {
        pack.file(p)
            .ok_or_else(|| PackError::Missing { path: p.into() })
    };
    let fmt = |p: &str| {
        let path = p.to_owned();
        move |error| PackError::Format { path, error }
    };
    let mut characters = Vec::new();
    for c in &m.characters {
        let CharacterParts {
            tree,
            features,
            poses,
            ..
        } = CharacterParts::parse(c, |p| pack.file(p))?;
        let (mut clusters, mut regions) = (0, 0);
        for i in 0..tree.node_count() {
            match tree.node(i).kind {
                NodeKind::Cluster => clusters += 1,
                NodeKind::Region => regions += 1,
                NodeKind::Sub => {}
            }
        }
        let mut clips = Vec::new();
        for k in &c.clips {
            let t = Track::parse(file(&k.track)?).map_err(fmt(&k.track))?;
            clips.push(ClipSummary {
                id: k.id.clone(),
                name_en: k.name.en.clone(),
                keys: t.keys.len(),
                duration_ms: t.duration_ms(),
                audio_ms: k.audio_ms,
            });
        }
        let scheme_bytes: usize = c
            .schemes
            .iter()
            .map(|s| pack.file(&s.file).map_or(0, <[u8]>::len))
            .sum();
        let nodes = tree.node_count() as f64;
        let reach = lianpu_format::reach::check(&tree, &features).map_err(|e| {
            PackError::Inconsistent(format!("character {}: node {}: {}", c.id, e.node, e.reason))
        })?;
        characters.push(CharacterSummary {
            id: c.id.clone(),
            name_zh: c.name.zh.clone(),
            name_en: c.name.en.clone(),
            role: c.role.clone(),
            feature_points: features.points.len(),
            feature_regions: features.regions.len(),
            samples: tree.header.sample_count,
            nodes: tree.header.node_count,
            cluster_nodes: clusters,
            region_nodes: regions,
            depth: tree.level_count(),
            tree_bytes: file(&c.tree)?.len(),
            bytes_per_node_geometry: file(&c.tree)?.len() as f64 / nodes,
            bytes_per_node_per_scheme: scheme_bytes as f64 / nodes / c.schemes.len().max(1) as f64,
            pose_library_bytes: file(&c.poses)?.len(),
            residual_bytes: poses
                .poses
                .iter()
                .map(|p| p.residuals.len() * lianpu_format::poses::RESIDUAL_LEN)
                .sum(),
            leaf_reach: reach.leaf,
            area_reach: reach.area,
            inner_reach: reach.inner,
            schemes: c
                .schemes
                .iter()
                .map(|s| match &s.split {
                    Some([l, r]) => format!("{} (split: left {l}, right {r})", s.id),
                    None => s.id.clone(),
                })
                .collect(),
            poses: poses
                .poses
                .iter()
                .map(|p| PoseSummary {
                    name: p.name.clone(),
                    category: p.category.name(),
                    displaced_points: p.displacements.len(),
                    residuals: p.residuals.len(),
                    moves: names_in_mask(p.action_units),
                })
                .collect(),
            clips,
        });
    }
    Ok(PackSummary {
        name: m.name.clone(),
        version: m.version.clone(),
        sequence: m.sequence,
        created: m.created.clone(),
        compiler: m.compiler.clone(),
        signed: pack.signature_text().is_some(),
        trusted_comment: lianpu_format::pack::trusted_comment(m),
        bytes: bytes.len(),
        characters,
        attract: m
            .attract
            .iter()
            .map(|a| format!("{}/{}/{}", a.character, a.scheme, a.clip))
            .collect(),
    })
}

pub fn print_human(s: &PackSummary) {
    println!(
        "pack {} version {} (sequence {}), created {}, by {}",
        s.name, s.version, s.sequence, s.created, s.compiler
    );
    println!(
        "  {} bytes, {}",
        s.bytes,
        if s.signed {
            "signature present, not verified (lianpu-content verify --key checks it)"
        } else {
            "NOT SIGNED"
        }
    );
    println!("  trusted comment to sign with: {}", s.trusted_comment);
    for c in &s.characters {
        println!(
            "\ncharacter {} — {} / {} ({})",
            c.id, c.name_zh, c.name_en, c.role
        );
        println!(
            "  feature points {}, feature regions {}",
            c.feature_points, c.feature_regions
        );
        println!(
            "  samples {}, nodes {} ({} cluster, {} region), tree depth {} levels",
            c.samples, c.nodes, c.cluster_nodes, c.region_nodes, c.depth
        );
        println!(
            "  tree {} bytes: {:.2} bytes per node for geometry and normal, {:.2} per node per scheme",
            c.tree_bytes, c.bytes_per_node_geometry, c.bytes_per_node_per_scheme
        );
        println!(
            "  pose library {} bytes, of which residuals {} bytes",
            c.pose_library_bytes, c.residual_bytes
        );
        println!(
            "  reach: samples up to {:.2} times their region's spacing (at most {}), a region's samples {:.1} discs of its extent (at most {}), inner nodes {:.3} times their children's sphere (at most {})",
            c.leaf_reach,
            lianpu_format::reach::LEAF_REACH,
            c.area_reach,
            lianpu_format::reach::AREA_REACH,
            c.inner_reach,
            lianpu_format::reach::INNER_REACH
        );
        println!("  schemes ({}): {}", c.schemes.len(), c.schemes.join(", "));
        println!("  poses ({}):", c.poses.len());
        for p in &c.poses {
            println!(
                "    {:<16} {:<10} {:>4} points, {:>6} residuals; moves {}",
                p.name,
                p.category,
                p.displaced_points,
                p.residuals,
                p.moves.join(" ")
            );
        }
        println!("  clips ({}):", c.clips.len());
        for k in &c.clips {
            println!(
                "    {:<16} {:>2} actions, {:>6} ms, audio {:>6} ms  {}",
                k.id, k.keys, k.duration_ms, k.audio_ms, k.name_en
            );
        }
    }
    println!("\nattract playlist: {}", s.attract.join(", "));
}
