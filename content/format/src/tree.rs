//! The splat tree: a breadth-first array of bounding-sphere nodes.
//! Byte layout: `content/FORMAT.md`, section "Splat tree".

use crate::bytes::{slice_at, table_len, Bytes, Put};
use crate::quant;
use crate::FormatError;

pub const MAGIC: [u8; 4] = *b"LPST";
/// Version 2 gives the node bits 29 to 31 a meaning: the normal cone.
/// Version 1 files (those bits zero: no cone) are still read.
pub const VERSION: u16 = 2;
pub const HEADER_LEN: usize = 64;
pub const NODE_LEN: usize = 12;
pub const UPPER_LEN: usize = 32;
pub const MAX_CHILDREN: u8 = 4;
pub const MAX_LEVELS: u32 = 64;
pub const NO_REGION: u16 = 0xFFFF;
/// The action unit of a cluster above the units (the root, the face).
pub const NO_ACTION_UNIT: u8 = 0xFF;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NodeKind {
    /// Above the feature regions: stored in absolute model coordinates in
    /// the upper table and refitted by the player every frame.
    Cluster = 0,
    /// The bounding sphere of one feature region (FFR), also in the upper table.
    Region = 1,
    /// A node of the 1-to-4 subdivision below a region, stored relative to
    /// its region as (alpha, beta, d). Leaves of this kind are the samples.
    Sub = 2,
}

/// Half-angle bounds, in degrees, of the normal-cone classes stored in a
/// node's bits 29 to 31. Class 0 bounds nothing (the node is never culled
/// as facing away); class k bounds the angle between the node's normal and
/// every sample normal below it by `CONE_DEGREES[k]`.
pub const CONE_DEGREES: [f32; 8] = [f32::INFINITY, 2.0, 5.0, 10.0, 20.0, 35.0, 55.0, 80.0];

/// The smallest class whose bound holds `degrees` (0 when none does).
pub fn cone_class(degrees: f32) -> u8 {
    (1..8)
        .find(|&k| degrees <= CONE_DEGREES[k])
        .map_or(0, |k| k as u8)
}

/// One node as the compiler hands it to the writer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NodeRecord {
    Upper {
        kind: NodeKind,
        upper: u32,
        region: u16,
        children: u8,
        cone: u8,
    },
    Sub {
        alpha: u16,
        beta: u16,
        d: i16,
        normal: u16,
        radius: u8,
        region: u16,
        children: u8,
        cone: u8,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpperNode {
    pub centre: [f32; 3],
    pub radius: f32,
    pub normal: [f32; 3],
    pub action_unit: u8,
    pub region: u16,
}

/// Everything the writer needs; `encode` lays it out.
pub struct TreeData {
    pub tree_id: u64,
    pub region_count: u32,
    pub d_scale: f32,
    pub radius_min: f32,
    /// Index of the first node of each level; `level_starts[0] == 0`.
    pub level_starts: Vec<u32>,
    pub upper: Vec<UpperNode>,
    pub nodes: Vec<NodeRecord>,
}

impl TreeData {
    pub fn encode(&self) -> Vec<u8> {
        let level_off = HEADER_LEN;
        let upper_off = level_off + self.level_starts.len() * 4;
        let upper_off = upper_off.next_multiple_of(16);
        let nodes_off = (upper_off + self.upper.len() * UPPER_LEN).next_multiple_of(16);
        let samples = self
            .nodes
            .iter()
            .filter(|n| matches!(n, NodeRecord::Sub { children: 0, .. }))
            .count();
        let mut out = Vec::with_capacity(nodes_off + self.nodes.len() * NODE_LEN);
        out.extend_from_slice(&MAGIC);
        out.put_u16(VERSION);
        out.put_u16(HEADER_LEN as u16);
        out.put_u32(self.nodes.len() as u32);
        out.put_u32(self.upper.len() as u32);
        out.put_u32(self.level_starts.len() as u32);
        out.put_u32(samples as u32);
        out.put_u32(self.region_count);
        out.put_f32(self.d_scale);
        out.put_f32(self.radius_min);
        out.put_f32(1.0 / quant::RADIUS_STEPS_PER_OCTAVE);
        out.put_u32(level_off as u32);
        out.put_u32(upper_off as u32);
        out.put_u32(nodes_off as u32);
        out.put_u64(self.tree_id);
        out.pad_to(HEADER_LEN);
        for &s in &self.level_starts {
            out.put_u32(s);
        }
        out.pad_to(upper_off);
        for u in &self.upper {
            out.put_vec3(u.centre);
            out.put_f32(u.radius);
            out.put_vec3(u.normal);
            out.put_u8(u.action_unit);
            out.put_u8(0);
            out.put_u16(u.region);
        }
        out.pad_to(nodes_off);
        for n in &self.nodes {
            let (w0, w1, w2) = match *n {
                NodeRecord::Upper {
                    kind,
                    upper,
                    region,
                    children,
                    cone,
                } => (upper, 0u32, pack_w2(region, 0, children, kind, cone)),
                NodeRecord::Sub {
                    alpha,
                    beta,
                    d,
                    normal,
                    radius,
                    region,
                    children,
                    cone,
                } => (
                    alpha as u32 | (beta as u32) << 16,
                    d as u16 as u32 | (normal as u32) << 16,
                    pack_w2(region, radius, children, NodeKind::Sub, cone),
                ),
            };
            out.put_u32(w0);
            out.put_u32(w1);
            out.put_u32(w2);
        }
        out
    }
}

fn pack_w2(region: u16, radius: u8, children: u8, kind: NodeKind, cone: u8) -> u32 {
    region as u32
        | (radius as u32) << 16
        | (children as u32) << 24
        | (kind as u32) << 27
        | ((cone & 7) as u32) << 29
}

/// A decoded node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Node {
    pub kind: NodeKind,
    pub children: u8,
    pub region: u16,
    /// Upper-table index for `Cluster` and `Region` nodes.
    pub upper: u32,
    pub alpha: f32,
    pub beta: f32,
    pub d: f32,
    pub normal: [f32; 3],
    /// Neutral-pose radius, in model units (centimetres for the demo rig).
    pub radius: f32,
    /// Normal-cone class (`CONE_DEGREES`); for cluster and region nodes it
    /// is about the upper table's normal.
    pub cone: u8,
}

#[derive(Clone, Copy, Debug)]
pub struct TreeHeader {
    /// 1 (no normal cones) or 2.
    pub version: u16,
    pub node_count: u32,
    pub upper_count: u32,
    pub level_count: u32,
    pub sample_count: u32,
    pub region_count: u32,
    pub d_scale: f32,
    pub radius_min: f32,
    pub level_offset: u32,
    pub upper_offset: u32,
    pub nodes_offset: u32,
    pub tree_id: u64,
}

/// A validated view of a tree file. Construction checks the whole structure,
/// so accessors index without further checks on the counts they rely on.
pub struct SplatTree<'a> {
    pub header: TreeHeader,
    level_starts: Vec<u32>,
    upper: Bytes<'a>,
    nodes: Bytes<'a>,
}

impl std::fmt::Debug for SplatTree<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SplatTree")
            .field("header", &self.header)
            .field("levels", &self.level_starts.len())
            .finish()
    }
}

impl<'a> SplatTree<'a> {
    pub fn parse_header(data: &'a [u8]) -> Result<TreeHeader, FormatError> {
        let mut b = Bytes::new(data);
        let version = b.file_header_from(MAGIC, 1..=VERSION, HEADER_LEN, "splat tree")?;
        let node_count = b.u32("node count")?;
        let upper_count = b.u32("upper node count")?;
        let level_count = b.u32("level count")?;
        let sample_count = b.u32("sample count")?;
        let region_count = b.u32("region count")?;
        let d_scale = b.f32("d scale")?;
        let radius_min = b.f32("radius minimum")?;
        let step = b.f32("radius step")?;
        let level_offset = b.u32("level table offset")?;
        let upper_offset = b.u32("upper table offset")?;
        let nodes_offset = b.u32("node array offset")?;
        let tree_id = b.u64("tree id")?;
        b.reserved(4, "tree header reserved")?;
        if d_scale <= 0.0 || radius_min <= 0.0 {
            return Err(FormatError::invalid(
                "tree scales",
                28,
                "d scale and radius minimum must be positive".into(),
            ));
        }
        if step != 1.0 / quant::RADIUS_STEPS_PER_OCTAVE {
            return Err(FormatError::invalid(
                "radius step",
                36,
                format!("{step}, this reader knows only 1/16"),
            ));
        }
        if level_count == 0 || level_count > MAX_LEVELS {
            return Err(FormatError::invalid(
                "level count",
                16,
                format!("{level_count}, must be 1 to {MAX_LEVELS}"),
            ));
        }
        if node_count == 0 || sample_count == 0 || sample_count > node_count {
            return Err(FormatError::invalid(
                "node count",
                8,
                format!("{node_count} nodes with {sample_count} samples"),
            ));
        }
        if upper_count > node_count || region_count > upper_count {
            return Err(FormatError::invalid(
                "upper node count",
                12,
                format!("{upper_count} upper nodes, {region_count} regions, {node_count} nodes"),
            ));
        }
        Ok(TreeHeader {
            version,
            node_count,
            upper_count,
            level_count,
            sample_count,
            region_count,
            d_scale,
            radius_min,
            level_offset,
            upper_offset,
            nodes_offset,
            tree_id,
        })
    }

    /// Parses and validates a complete tree file.
    pub fn parse(data: &'a [u8]) -> Result<Self, FormatError> {
        let header = Self::parse_header(data)?;
        let mut levels = slice_at(
            data,
            header.level_offset,
            table_len(header.level_count, 4, "level table")?,
            "level table",
        )?;
        let upper = slice_at(
            data,
            header.upper_offset,
            table_len(header.upper_count, UPPER_LEN, "upper table")?,
            "upper table",
        )?;
        let nodes = slice_at(
            data,
            header.nodes_offset,
            table_len(header.node_count, NODE_LEN, "node array")?,
            "node array",
        )?;
        if (header.level_offset as usize) < HEADER_LEN
            || (header.upper_offset as usize) < header.level_offset as usize + levels.len()
            || (header.nodes_offset as usize) < header.upper_offset as usize + upper.len()
        {
            return Err(FormatError::invalid(
                "tree section offsets",
                40,
                "sections overlap or are out of order".into(),
            ));
        }
        if nodes.offset() + nodes.len() != data.len() {
            return Err(FormatError::invalid(
                "tree file length",
                data.len(),
                format!(
                    "{} bytes after the node array",
                    data.len() as i64 - (nodes.offset() + nodes.len()) as i64
                ),
            ));
        }
        // The alignment gaps between sections carry nothing: a flipped
        // byte there is damage, as anywhere else.
        let gaps = [
            HEADER_LEN..header.level_offset as usize,
            levels.offset() + levels.len()..header.upper_offset as usize,
            upper.offset() + upper.len()..header.nodes_offset as usize,
        ];
        for gap in gaps {
            if let Some(i) = data[gap.clone()].iter().position(|&b| b != 0) {
                return Err(FormatError::invalid(
                    "tree padding",
                    gap.start + i,
                    "padding between sections is not zero".into(),
                ));
            }
        }
        let mut level_starts = Vec::with_capacity(header.level_count as usize);
        for _ in 0..header.level_count {
            level_starts.push(levels.u32("level start")?);
        }
        let tree = SplatTree {
            header,
            level_starts,
            upper,
            nodes,
        };
        tree.validate_structure()?;
        Ok(tree)
    }

    fn validate_structure(&self) -> Result<(), FormatError> {
        let h = &self.header;
        if self.level_starts[0] != 0 {
            return Err(FormatError::invalid(
                "level table",
                h.level_offset as usize,
                "level 0 must start at node 0".into(),
            ));
        }
        if self.level_range(0).len() != 1 {
            return Err(FormatError::invalid(
                "level table",
                h.level_offset as usize,
                "level 0 must hold exactly the root".into(),
            ));
        }
        for l in 1..h.level_count as usize {
            if self.level_starts[l] <= self.level_starts[l - 1]
                || self.level_starts[l] >= h.node_count
            {
                return Err(FormatError::invalid(
                    "level table",
                    h.level_offset as usize + 4 * l,
                    format!(
                        "level {l} starts at {}, not after level {} and inside {} nodes",
                        self.level_starts[l],
                        l - 1,
                        h.node_count
                    ),
                ));
            }
        }
        // Upper nodes must be numbered in breadth-first order, and every
        // child count must add up to exactly the next level.
        let mut next_upper = 0u32;
        let mut leaves = 0u32;
        let mut regions_seen = 0u32;
        let mut parent_of_next: Vec<(NodeKind, u16)> = vec![(NodeKind::Cluster, NO_REGION)];
        // Each region's sphere bounds its samples: a sub node larger than
        // its region is no sample of it (a hostile pack's huge splats).
        let mut region_radius = vec![f32::NAN; h.region_count as usize];
        for l in 0..h.level_count as usize {
            let range = self.level_range(l);
            if range.len() != parent_of_next.len() {
                return Err(FormatError::invalid(
                    "tree levels",
                    self.node_offset(range.start),
                    format!(
                        "level {l} holds {} nodes but its parents have {} children",
                        range.len(),
                        parent_of_next.len()
                    ),
                ));
            }
            let mut children_next = Vec::new();
            for (i, (pkind, pregion)) in range.clone().zip(parent_of_next.iter().copied()) {
                let n = self.raw_node(i)?;
                let at = self.node_offset(i);
                let bad = |reason: String| {
                    Err(FormatError::invalid(
                        "tree node",
                        at,
                        format!("node {i}: {reason}"),
                    ))
                };
                if n.children > MAX_CHILDREN {
                    return bad(format!("{} children, at most {MAX_CHILDREN}", n.children));
                }
                match (pkind, n.kind) {
                    (NodeKind::Cluster, NodeKind::Cluster | NodeKind::Region) => {}
                    (NodeKind::Region | NodeKind::Sub, NodeKind::Sub) => {
                        if n.region != pregion {
                            return bad(format!(
                                "region {} differs from its parent's {pregion}",
                                n.region
                            ));
                        }
                    }
                    (p, c) => return bad(format!("a {c:?} node under a {p:?} node")),
                }
                if i == 0 && n.kind != NodeKind::Cluster {
                    return bad("the root must be a cluster".into());
                }
                match n.kind {
                    NodeKind::Cluster | NodeKind::Region => {
                        if n.upper != next_upper {
                            return bad(format!("upper index {}, expected {next_upper}", n.upper));
                        }
                        next_upper += 1;
                        if n.children == 0 {
                            return bad("an upper node without children".into());
                        }
                        let u = self.upper(n.upper)?;
                        let region_ok = match n.kind {
                            NodeKind::Cluster => n.region == NO_REGION && u.region == NO_REGION,
                            _ => (n.region as u32) < h.region_count && u.region == n.region,
                        };
                        if !region_ok {
                            return bad(format!(
                                "region {} (upper table says {})",
                                n.region, u.region
                            ));
                        }
                        if n.kind == NodeKind::Region {
                            regions_seen += 1;
                            region_radius[n.region as usize] = u.radius;
                        }
                    }
                    NodeKind::Sub => {
                        if n.children == 0 {
                            leaves += 1;
                        }
                        let bound = region_radius
                            .get(n.region as usize)
                            .copied()
                            .unwrap_or(f32::NAN);
                        // A NaN bound (no region sphere) fails too.
                        if bound.is_nan() || n.radius > bound * (1.0 + 1e-4) + 1e-6 {
                            return bad(format!(
                                "radius {} is larger than its region's sphere ({bound})",
                                n.radius
                            ));
                        }
                    }
                }
                children_next.extend(std::iter::repeat_n((n.kind, n.region), n.children as usize));
            }
            parent_of_next = children_next;
        }
        if !parent_of_next.is_empty() {
            return Err(FormatError::invalid(
                "tree levels",
                self.node_offset(h.node_count as usize - 1),
                "the last level has children".into(),
            ));
        }
        if next_upper != h.upper_count || leaves != h.sample_count || regions_seen > h.region_count
        {
            return Err(FormatError::invalid(
                "tree counts",
                8,
                format!("header says {} upper nodes and {} samples, the tree holds {next_upper} and {leaves}", h.upper_count, h.sample_count),
            ));
        }
        Ok(())
    }

    fn node_offset(&self, i: usize) -> usize {
        self.nodes.offset() + i * NODE_LEN
    }

    pub fn level_count(&self) -> usize {
        self.level_starts.len()
    }

    pub fn level_range(&self, level: usize) -> std::ops::Range<usize> {
        let start = self.level_starts[level] as usize;
        let end = self
            .level_starts
            .get(level + 1)
            .map_or(self.header.node_count as usize, |&s| s as usize);
        start..end
    }

    pub fn node_count(&self) -> usize {
        self.header.node_count as usize
    }

    /// The raw 12-byte records, for upload to the GPU as they are.
    pub fn node_bytes(&self) -> &'a [u8] {
        self.nodes.rest()
    }

    fn raw_node(&self, i: usize) -> Result<Node, FormatError> {
        let rec = self.nodes.rest();
        let at = i * NODE_LEN;
        let word =
            |k: usize| u32::from_le_bytes(rec[at + 4 * k..at + 4 * k + 4].try_into().unwrap());
        let (w0, w1, w2) = (word(0), word(1), word(2));
        let kind = match (w2 >> 27) & 3 {
            0 => NodeKind::Cluster,
            1 => NodeKind::Region,
            2 => NodeKind::Sub,
            k => {
                return Err(FormatError::invalid(
                    "node kind",
                    self.node_offset(i) + 8,
                    format!("node {i}: unknown kind {k}"),
                ))
            }
        };
        let cone = (w2 >> 29) as u8;
        if cone != 0 && self.header.version < 2 {
            return Err(FormatError::invalid(
                "node reserved bits",
                self.node_offset(i) + 8,
                format!("node {i}"),
            ));
        }
        let children = ((w2 >> 24) & 7) as u8;
        let region = (w2 & 0xffff) as u16;
        let rq = ((w2 >> 16) & 0xff) as u8;
        Ok(match kind {
            NodeKind::Sub => Node {
                kind,
                children,
                region,
                upper: u32::MAX,
                alpha: quant::decode_ab(w0 as u16),
                beta: quant::decode_ab((w0 >> 16) as u16),
                d: quant::decode_d(w1 as u16 as i16, self.header.d_scale),
                normal: quant::decode_normal((w1 >> 16) as u16),
                radius: quant::decode_radius(rq, self.header.radius_min),
                cone,
            },
            _ => {
                if w1 != 0 || rq != 0 {
                    return Err(FormatError::invalid(
                        "upper node",
                        self.node_offset(i),
                        format!("node {i}: unused fields are not zero"),
                    ));
                }
                Node {
                    kind,
                    children,
                    region,
                    upper: w0,
                    alpha: 0.0,
                    beta: 0.0,
                    d: 0.0,
                    normal: [0.0, 0.0, 1.0],
                    radius: 0.0,
                    cone,
                }
            }
        })
    }

    /// Node `i`; `i` must be below `node_count()`.
    pub fn node(&self, i: usize) -> Node {
        self.raw_node(i).expect("validated at parse")
    }

    pub fn upper(&self, i: u32) -> Result<UpperNode, FormatError> {
        if i >= self.header.upper_count {
            return Err(FormatError::invalid(
                "upper index",
                0,
                format!("{i} of {}", self.header.upper_count),
            ));
        }
        let mut b = self.upper;
        b.take(i as usize * UPPER_LEN, "upper table")?;
        let centre = b.vec3("upper centre")?;
        let radius = b.f32("upper radius")?;
        let normal = b.vec3("upper normal")?;
        let action_unit = b.u8("upper action unit")?;
        b.reserved(1, "upper reserved")?;
        let region = b.u16("upper region")?;
        if radius < 0.0 {
            return Err(FormatError::invalid(
                "upper radius",
                b.offset(),
                format!("upper node {i} has radius {radius}"),
            ));
        }
        if action_unit as usize >= crate::action_units::ACTION_UNITS.len()
            && action_unit != NO_ACTION_UNIT
        {
            return Err(FormatError::invalid(
                "upper action unit",
                b.offset(),
                format!(
                    "upper node {i}: action unit {action_unit}, there are {} (255 above them)",
                    crate::action_units::ACTION_UNITS.len()
                ),
            ));
        }
        Ok(UpperNode {
            centre,
            radius,
            normal,
            action_unit,
            region,
        })
    }

    /// Index of each node's first child, from the running sum of child
    /// counts; the file stores only the counts (as QSplat does).
    pub fn first_children(&self) -> Vec<u32> {
        let mut out = Vec::with_capacity(self.node_count());
        let mut next = 1u32;
        for i in 0..self.node_count() {
            out.push(next);
            next += self.node(i).children as u32;
        }
        out
    }

    /// How many whole levels a prefix of `len` bytes of the file holds: what
    /// a streaming reader may draw before the rest arrives.
    pub fn complete_levels(&self, len: usize) -> usize {
        (0..self.level_count())
            .take_while(|&l| self.nodes.offset() + self.level_range(l).end * NODE_LEN <= len)
            .count()
    }
}
