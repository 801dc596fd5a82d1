//! Packs at the edge of the format's rules, for the tests and benchmarks
//! of bounded work per frame: every splat as large as a reader accepts
//! (FORMAT.md, "Reach"). What a careless exporter signed by a museum's own
//! key could produce, without breaking any rule.

use lianpu_format::features::FeatureTable;
use lianpu_format::pack::{CharacterParts, Pack};
use lianpu_format::quant;
use lianpu_format::reach::{Geometry, AREA_REACH, INNER_REACH, LEAF_REACH};
use lianpu_format::tree::{NodeKind, SplatTree};

use crate::signing::SecretKey;

/// The largest radius code whose radius is at most `r` (code 0 if none).
fn code_at_most(r: f32, radius_min: f32) -> u8 {
    (0..=255u8)
        .rev()
        .find(|&q| quant::decode_radius(q, radius_min) <= r)
        .unwrap_or(0)
}

/// `tree`'s file with every sub node as large as the rules allow: each
/// sample at its region's share of the area reach (and within the leaf
/// reach and its region's sphere), each inner node at the inner reach of
/// its children so grown.
pub fn widest_tree(bytes: &[u8], features: &FeatureTable) -> Result<Vec<u8>, String> {
    let tree = SplatTree::parse(bytes).map_err(|e| e.to_string())?;
    let g = Geometry::of(&tree, features).map_err(|e| e.reason)?;
    let h = tree.header;
    let mut region_sphere = vec![f32::INFINITY; g.samples.len()];
    for i in 0..tree.node_count() {
        let n = tree.node(i);
        if n.kind == NodeKind::Region {
            region_sphere[n.region as usize] =
                tree.upper(n.upper).map_err(|e| e.to_string())?.radius;
        }
    }
    // Just under the limits: a reader's f32 sums may round the other way.
    const UNDER: f32 = 0.995;
    let mut radius: Vec<f32> = (0..tree.node_count())
        .map(|i| tree.node(i).radius)
        .collect();
    let mut code = vec![None; tree.node_count()];
    // Breadth-first order: children come after their parents.
    for i in (0..tree.node_count()).rev() {
        let n = tree.node(i);
        if n.kind != NodeKind::Sub {
            continue;
        }
        let r = n.region as usize;
        let want = if n.children == 0 {
            g.spacing(r) * LEAF_REACH.min(AREA_REACH.sqrt()) * UNDER
        } else {
            g.children_sphere(i, n.children, |c| radius[c]) * INNER_REACH * UNDER
        };
        let q = code_at_most(want.min(region_sphere[r]), h.radius_min);
        radius[i] = quant::decode_radius(q, h.radius_min);
        code[i] = Some(q);
    }
    let mut out = bytes.to_vec();
    for (i, q) in code.iter().enumerate() {
        if let Some(q) = q {
            // Bits 16-23 of the node's third word (little-endian).
            out[h.nodes_offset as usize + 12 * i + 10] = *q;
        }
    }
    Ok(out)
}

/// `pack` with every character's tree made [`widest_tree`], signed by
/// `key` (or unsigned).
pub fn widest_pack(pack: &[u8], key: Option<&SecretKey>) -> Result<Vec<u8>, String> {
    let opened = Pack::open(pack).map_err(|e| e.to_string())?;
    crate::packing::repacked(pack, key, |manifest, files| {
        for c in &manifest.characters {
            let parts = CharacterParts::parse(c, |p| opened.file(p)).map_err(|e| e.to_string())?;
            let tree = opened.file(&c.tree).unwrap_or_default();
            let wide = widest_tree(tree, &parts.features)?;
            if let Some(f) = files.iter_mut().find(|f| f.0 == c.tree) {
                f.1 = wide;
            }
        }
        Ok(())
    })
}
