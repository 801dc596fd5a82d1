//! The CPU's share of putting a tree on the GPU, and the bytes a
//! streaming face reads its later levels from.

use std::ops::Range;
use std::sync::Arc;

use lianpu_anim::pose::UpperTree;
use lianpu_format::tree::SplatTree;

use crate::error::RenderError;

/// The CPU's share of putting a tree on the GPU (O(nodes): child
/// offsets, the upper tree, level ranges), done once per character and
/// off the frame loop (it is `Send`), so a switch never stalls a frame.
pub struct FacePlan {
    pub(super) header: lianpu_format::tree::TreeHeader,
    pub(super) node_bytes: usize,
    pub(super) levels: Vec<Range<usize>>,
    pub(super) upper_normals: Vec<[f32; 3]>,
    pub(super) upper_tree: UpperTree,
    pub(super) first_children: Vec<u32>,
    /// Where the node records lie in the bytes the face streams from.
    pub(super) source_range: Option<Range<usize>>,
    /// Each region's sample spacing at the neutral pose (empty: unknown,
    /// and the face's samples are never narrowed).
    pub(super) spacing: Vec<f32>,
}

impl FacePlan {
    pub fn new(tree: &SplatTree) -> FacePlan {
        FacePlan {
            header: tree.header,
            node_bytes: tree.node_bytes().len(),
            levels: (0..tree.level_count())
                .map(|l| tree.level_range(l))
                .collect(),
            upper_normals: (0..tree.header.upper_count)
                .map(|i| tree.upper(i).map(|u| u.normal).unwrap_or([0.0, 0.0, 1.0]))
                .collect(),
            upper_tree: UpperTree::new(tree),
            first_children: tree.first_children(),
            source_range: None,
            spacing: Vec::new(),
        }
    }

    /// This plan, with each region's sample spacing (as
    /// `lianpu_format::reach::Geometry::spacing` measures it), so that a
    /// view's `leaf_reach` can narrow its samples.
    pub fn with_spacing(self, spacing: Vec<f32>) -> FacePlan {
        // A region of unknown or degenerate spacing is never narrowed.
        let spacing = spacing
            .into_iter()
            .map(|s| {
                if s > 0.0 && s.is_finite() {
                    s
                } else {
                    f32::INFINITY
                }
            })
            .collect();
        FacePlan { spacing, ..self }
    }

    /// A plan for streaming from `source`, which must hold `tree`'s bytes.
    pub fn in_source(tree: &SplatTree, source: &[u8]) -> Result<FacePlan, RenderError> {
        let range = range_in(source, tree.node_bytes()).ok_or_else(|| {
            RenderError::Stream("the tree does not lie in the bytes given to stream it from".into())
        })?;
        Ok(FacePlan {
            source_range: Some(range),
            ..FacePlan::new(tree)
        })
    }
}

/// Bytes of a pack kept alive while its face streams from them.
pub type Source = Arc<dyn AsRef<[u8]> + Send + Sync>;

pub(super) struct Pending {
    pub source: Source,
    /// Where the node records lie in `source`.
    pub nodes: Range<usize>,
    pub next_level: usize,
}

/// The range `inner` occupies inside `outer`, when it lies there.
fn range_in(outer: &[u8], inner: &[u8]) -> Option<Range<usize>> {
    let start = (inner.as_ptr() as usize).checked_sub(outer.as_ptr() as usize)?;
    (start + inner.len() <= outer.len()).then_some(start..start + inner.len())
}
