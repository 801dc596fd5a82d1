//! The records the GPU reads and writes, laid out as the WGSL structs
//! they mirror (std430); their sizes are pinned here and checked against
//! naga's layout of the shaders in the crate's tests.

use bytemuck::{Pod, Zeroable};
use lianpu_format::tree::SplatTree;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(crate) struct CutUniforms {
    pub view_proj: [[f32; 4]; 4],
    pub view: [[f32; 4]; 4],
    pub planes: [[f32; 4]; 6],
    pub focal_px: f32,
    pub threshold_px: f32,
    pub d_scale: f32,
    pub radius_min: f32,
    pub node_count: u32,
    pub splat_capacity: u32,
    pub leaf_from: u32,
    pub flags: u32,
    pub residual_count: u32,
    pub small_px: f32,
    /// Words of node records in each of the `cut_nodes` chunks.
    pub node_chunk_words: u32,
    pub leaf_reach: f32,
}

/// `CutUniforms::flags`, as cut.wgsl's `FLAG_` constants.
pub(crate) struct CutFlags;

impl CutFlags {
    /// No frustum or back-face culling.
    pub const NO_CULLING: u32 = 1;
    /// No level of detail: every leaf (the benchmark's draw-everything).
    pub const NO_DETAIL: u32 = 2;
}

// The WGSL structs these mirror have these sizes (std430 layout).
const _: () = assert!(std::mem::size_of::<CutUniforms>() == 272);

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(crate) struct RegionGpu {
    pub a: [f32; 4],
    pub b: [f32; 4],
    pub c: [f32; 4],
    pub n: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(crate) struct UpperGpu {
    pub sphere: [f32; 4],
    pub normal: [f32; 4],
}

/// One drawn splat as the cut writes it (and as the CPU reference path
/// uploads it): 32 bytes, so 4 M of them fit a 128 MiB binding.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct Splat {
    pub sphere: [f32; 4],
    /// Normal as four signed 8-bit components (WGSL `pack4x8snorm`).
    pub normal: u32,
    /// sRGB colour and alpha, as the colour column stores it.
    pub colour: u32,
    pub node: u32,
    pub _pad: u32,
}

pub(crate) const SPLAT_BYTES: u64 = std::mem::size_of::<Splat>() as u64;
/// The cut's counts at the start of a frame, as cut.wgsl's `DrawArgs`
/// (four free words, then the large and small splats and the narrowed).
pub(crate) const DRAW_ARGS: [u32; 8] = [0; 8];
/// A splat's quad: four vertices, two triangles of six indices.
pub(crate) const VERTICES_PER_SPLAT: u32 = 4;
pub(crate) const INDICES_PER_SPLAT: u32 = 6;
/// Splats per indexed draw: their vertices fit 16-bit indices, and one
/// small index buffer serves every chunk through its base vertex.
pub(crate) const SPLATS_PER_CHUNK: u32 = 16_384;
/// One chunk's `draw_indexed_indirect` arguments (index count, instance
/// count, first index, base vertex, first instance), as cut.wgsl's
/// `DrawChunk`.
pub(crate) const CHUNK_ARGS_BYTES: u64 = 20;

/// The chunks' draw arguments for `large` splats out of `chunks` chunks.
pub(crate) fn chunk_args(large: u32, chunks: u32) -> Vec<[u32; 5]> {
    (0..chunks)
        .map(|k| {
            let first = k * SPLATS_PER_CHUNK;
            let n = large.saturating_sub(first).min(SPLATS_PER_CHUNK);
            [INDICES_PER_SPLAT * n, 1, 0, VERTICES_PER_SPLAT * first, 0]
        })
        .collect()
}

/// The index buffer's contents: each chunk's quads as (0 1 2) (2 1 3).
pub(crate) fn quad_indices() -> Vec<u16> {
    (0..SPLATS_PER_CHUNK)
        .flat_map(|q| {
            let b = (4 * q) as u16;
            [b, b + 1, b + 2, b + 2, b + 1, b + 3]
        })
        .collect()
}

/// The face-independent part of a frame's cut parameters (the face adds
/// its own: scales, node counts, capacities).
#[derive(Clone, Copy, Debug)]
pub(crate) struct CutView {
    pub view_proj: [[f32; 4]; 4],
    pub view: [[f32; 4]; 4],
    pub planes: [[f32; 4]; 6],
    pub focal_px: f32,
    pub threshold_px: f32,
    /// `CutFlags`.
    pub flags: u32,
    pub small_px: f32,
    /// No sample is drawn wider than this many times its region's spacing.
    pub leaf_reach: f32,
}

/// What the face adds to a `CutView`: its tree's scales and what of it is
/// on the GPU, its capacities.
pub(crate) struct FaceScales {
    pub d_scale: f32,
    pub radius_min: f32,
    /// Nodes uploaded so far.
    pub loaded: u32,
    pub splat_capacity: u32,
    /// The first node standing in for a leaf (`u32::MAX` once complete).
    pub leaf_from: u32,
    pub residual_count: u32,
    /// Whole nodes in each `cut_nodes` chunk.
    pub chunk_nodes: u32,
}

impl CutView {
    /// cut.wgsl's `Uniforms` for a face.
    pub fn to_raw(self, face: &FaceScales) -> CutUniforms {
        CutUniforms {
            view_proj: self.view_proj,
            view: self.view,
            planes: self.planes,
            focal_px: self.focal_px,
            threshold_px: self.threshold_px,
            d_scale: face.d_scale,
            radius_min: face.radius_min,
            node_count: face.loaded,
            splat_capacity: face.splat_capacity,
            leaf_from: face.leaf_from,
            flags: self.flags,
            residual_count: face.residual_count,
            small_px: self.small_px,
            node_chunk_words: 3 * face.chunk_nodes,
            leaf_reach: self.leaf_reach,
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(crate) struct DrawUniforms {
    pub view_proj: [[f32; 4]; 4],
    pub right: [f32; 4],
    pub up: [f32; 4],
    pub toward: [f32; 4],
    /// Key and fill directions (towards the light, world space), their
    /// strengths in w.
    pub key: [f32; 4],
    pub fill: [f32; 4],
    pub background: [f32; 4],
    pub shape: u32,
    /// Filled in by the face (`Face::begin_frame`).
    pub splat_capacity: u32,
    pub ambient: f32,
    /// Filled in by the face: where its paint comes from (paint::mode).
    pub paint: u32,
    /// Width, height, focal length (pixels), largest compute-drawn splat.
    pub viewport: [f32; 4],
}

// As splat_common.wgsl's Uniforms (std430).
const _: () = assert!(std::mem::size_of::<DrawUniforms>() == 192);

/// The frontier state the cut's dispatches share (see cut.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(crate) struct FrontierState {
    pub count: u32,
    pub next_count: u32,
    pub capacity: u32,
    pub _pad: u32,
}

/// What the CPU reference path uploads for node `i` at `sphere`.
pub fn splat_for(tree: &SplatTree, i: u32, sphere: (glam::Vec3, f32), colours: &[u8]) -> Splat {
    let normal = lianpu_anim::cut::node_normal(tree, &tree.node(i as usize));
    let snorm = |x: f32| ((x.clamp(-1.0, 1.0) * 127.0).round() as i8) as u8 as u32;
    let c = 4 * i as usize;
    Splat {
        sphere: sphere.0.extend(sphere.1).to_array(),
        normal: snorm(normal.x) | snorm(normal.y) << 8 | snorm(normal.z) << 16,
        colour: u32::from_le_bytes(colours[c..c + 4].try_into().expect("4 bytes")),
        node: i,
        _pad: 0,
    }
}

#[cfg(test)]
mod chunk_tests {
    use super::*;

    #[test]
    fn chunks_cover_the_splats_once_each_with_their_own_vertices() {
        let n = 2 * SPLATS_PER_CHUNK + 7;
        let args = chunk_args(n, 4);
        assert_eq!(
            args,
            [
                [6 * SPLATS_PER_CHUNK, 1, 0, 0, 0],
                [6 * SPLATS_PER_CHUNK, 1, 0, 4 * SPLATS_PER_CHUNK, 0],
                [6 * 7, 1, 0, 8 * SPLATS_PER_CHUNK, 0],
                [0, 1, 0, 12 * SPLATS_PER_CHUNK, 0],
            ]
        );
        let idx = quad_indices();
        assert_eq!(idx.len() as u32, INDICES_PER_SPLAT * SPLATS_PER_CHUNK);
        assert_eq!(&idx[6..12], &[4, 5, 6, 6, 5, 7]);
        // The last quad's last vertex is the largest 16-bit index.
        assert_eq!(*idx.last().unwrap(), u16::MAX);
    }
}
