//! The pose library: key poses (FAPs) as sparse feature-point displacements,
//! the FACS table (which action units each pose moves) and optional
//! per-sample residuals ("point movement").

use crate::bytes::{put_name, read_name, slice_at, table_len, Bytes, Put};
use crate::FormatError;

pub const MAGIC: [u8; 4] = *b"LPPL";
pub const VERSION: u16 = 1;
pub const HEADER_LEN: usize = 32;
pub const ENTRY_LEN: usize = 48;
pub const DISP_LEN: usize = 16;
pub const RESIDUAL_LEN: usize = 12;
pub const NAME_LEN: usize = 24;
/// The most poses a library may hold: a track's weights index them with a
/// u16, and the player blends over them every frame, so a library of
/// hundreds of thousands (within every other rule) would stall a kiosk.
/// Rigs carry tens (ARKit's 52) to a few hundred.
pub const MAX_POSES: u32 = 4096;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoseCategory {
    Expression = 0,
    Modifier = 1,
    Phoneme = 2,
    Other = 3,
}

impl PoseCategory {
    pub fn from_u8(v: u8) -> Option<Self> {
        [Self::Expression, Self::Modifier, Self::Phoneme, Self::Other]
            .get(v as usize)
            .copied()
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Expression => "expression",
            Self::Modifier => "modifier",
            Self::Phoneme => "phoneme",
            Self::Other => "other",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Displacement {
    pub point: u32,
    pub delta: [f32; 3],
}

/// A sample's correction at full weight of the pose, in steps: alpha and
/// beta in the library's `residual_ab_scale`, d in its `residual_d_scale`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Residual {
    pub node: u32,
    pub d_alpha: i16,
    pub d_beta: i16,
    pub d_d: i16,
}

impl Residual {
    /// Quantises a local (alpha, beta, d) offset with the library's scales.
    pub fn encode(node: u32, delta: [f32; 3], [ab_scale, d_scale]: [f32; 2]) -> Residual {
        Residual {
            node,
            d_alpha: crate::quant::encode_residual(delta[0], ab_scale),
            d_beta: crate::quant::encode_residual(delta[1], ab_scale),
            d_d: crate::quant::encode_residual(delta[2], d_scale),
        }
    }

    /// The local (alpha, beta, d) offset at full weight.
    pub fn delta(&self, [ab_scale, d_scale]: [f32; 2]) -> [f32; 3] {
        [
            crate::quant::decode_residual(self.d_alpha, ab_scale),
            crate::quant::decode_residual(self.d_beta, ab_scale),
            crate::quant::decode_residual(self.d_d, d_scale),
        ]
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    pub name: String,
    pub category: PoseCategory,
    pub action_units: u32,
    pub displacements: Vec<Displacement>,
    pub residuals: Vec<Residual>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct PoseLibrary {
    pub point_count: u32,
    pub node_count: u32,
    pub residual_ab_scale: f32,
    pub residual_d_scale: f32,
    pub poses: Vec<Pose>,
}

impl PoseLibrary {
    /// `[residual_ab_scale, residual_d_scale]`, as residuals take them.
    pub fn residual_scales(&self) -> [f32; 2] {
        [self.residual_ab_scale, self.residual_d_scale]
    }

    pub fn encode(&self) -> Vec<u8> {
        let dir_off = HEADER_LEN;
        let mut body_off = dir_off + self.poses.len() * ENTRY_LEN;
        let mut out = Vec::new();
        out.extend_from_slice(&MAGIC);
        out.put_u16(VERSION);
        out.put_u16(HEADER_LEN as u16);
        out.put_u32(self.poses.len() as u32);
        out.put_u32(self.point_count);
        out.put_u32(self.node_count);
        out.put_f32(self.residual_d_scale);
        out.put_f32(self.residual_ab_scale);
        out.pad_to(HEADER_LEN);
        for p in &self.poses {
            put_name(&mut out, &p.name, NAME_LEN);
            out.put_u8(p.category as u8);
            out.put_u8(0);
            out.put_u16(0);
            out.put_u32(p.action_units);
            out.put_u32(body_off as u32);
            out.put_u32(p.displacements.len() as u32);
            body_off += p.displacements.len() * DISP_LEN;
            out.put_u32(body_off as u32);
            out.put_u32(p.residuals.len() as u32);
            body_off += p.residuals.len() * RESIDUAL_LEN;
        }
        for p in &self.poses {
            for d in &p.displacements {
                out.put_u32(d.point);
                out.put_vec3(d.delta);
            }
            for r in &p.residuals {
                out.put_u32(r.node);
                out.put_i16(r.d_alpha);
                out.put_i16(r.d_beta);
                out.put_i16(r.d_d);
                out.put_u16(0);
            }
        }
        out
    }

    pub fn parse(data: &[u8]) -> Result<Self, FormatError> {
        let mut b = Bytes::new(data);
        b.file_header(MAGIC, VERSION, HEADER_LEN, "pose library")?;
        let count = b.u32("pose count")?;
        if count > MAX_POSES {
            return Err(FormatError::invalid(
                "pose count",
                8,
                format!("{count} poses: a library holds at most {MAX_POSES}"),
            ));
        }
        let point_count = b.u32("pose point count")?;
        let node_count = b.u32("pose node count")?;
        let residual_d_scale = b.f32("residual d scale")?;
        let residual_ab_scale = b.f32("residual alpha-beta scale")?;
        b.reserved(HEADER_LEN - 28, "pose header reserved")?;
        if residual_d_scale <= 0.0 || residual_ab_scale <= 0.0 {
            return Err(FormatError::invalid(
                "residual d scale",
                20,
                "must be positive".into(),
            ));
        }
        let mut dir = b.take(
            table_len(count, ENTRY_LEN, "pose directory")?,
            "pose directory",
        )?;
        let mut poses = Vec::with_capacity(count as usize);
        let mut names = std::collections::HashSet::with_capacity(count as usize);
        let mut end = dir.offset() + dir.len();
        for i in 0..count {
            let at = dir.offset();
            let name = read_name(&mut dir, NAME_LEN, "pose name")?;
            let cat = dir.u8("pose category")?;
            dir.reserved(3, "pose entry reserved")?;
            let action_units = dir.u32("pose action units")?;
            let disp_off = dir.u32("displacement offset")?;
            let disp_count = dir.u32("displacement count")?;
            let res_off = dir.u32("residual offset")?;
            let res_count = dir.u32("residual count")?;
            let bad = |reason: String| {
                Err(FormatError::invalid(
                    "pose entry",
                    at,
                    format!("pose {i} ({name}): {reason}"),
                ))
            };
            let Some(category) = PoseCategory::from_u8(cat) else {
                return bad(format!("unknown category {cat}"));
            };
            if action_units >> crate::action_units::ACTION_UNITS.len() != 0 {
                return bad(format!(
                    "action unit mask {action_units:#x} names unknown units"
                ));
            }
            if !names.insert(name.clone()) {
                return bad("name repeats an earlier pose".into());
            }
            // Tables follow one another in directory order: no table is
            // shared or overlaps another, so nothing decodes to more than
            // the file holds.
            if disp_off as usize != end {
                return bad(format!(
                    "displacements at byte {disp_off}, the previous table ends at {end}"
                ));
            }
            let mut ds = slice_at(
                data,
                disp_off,
                table_len(disp_count, DISP_LEN, "displacements")?,
                "displacements",
            )?;
            let mut displacements = Vec::with_capacity(disp_count as usize);
            for _ in 0..disp_count {
                let point = ds.u32("displacement point")?;
                let delta = ds.vec3("displacement")?;
                if point >= point_count
                    || displacements
                        .last()
                        .is_some_and(|d: &Displacement| d.point >= point)
                {
                    return bad(format!(
                        "displacement of point {point} is out of range or out of order"
                    ));
                }
                displacements.push(Displacement { point, delta });
            }
            if res_off as usize != ds.offset() {
                return bad(format!(
                    "residuals at byte {res_off}, the displacements end at {}",
                    ds.offset()
                ));
            }
            let mut rs = slice_at(
                data,
                res_off,
                table_len(res_count, RESIDUAL_LEN, "residuals")?,
                "residuals",
            )?;
            let mut residuals = Vec::with_capacity(res_count as usize);
            for _ in 0..res_count {
                let node = rs.u32("residual node")?;
                let r = Residual {
                    node,
                    d_alpha: rs.i16("residual")?,
                    d_beta: rs.i16("residual")?,
                    d_d: rs.i16("residual")?,
                };
                rs.reserved(2, "residual reserved")?;
                if node >= node_count || residuals.last().is_some_and(|p: &Residual| p.node >= node)
                {
                    return bad(format!(
                        "residual for node {node} is out of range or out of order"
                    ));
                }
                residuals.push(r);
            }
            end = rs.offset();
            poses.push(Pose {
                name,
                category,
                action_units,
                displacements,
                residuals,
            });
        }
        if end != data.len() {
            return Err(FormatError::invalid(
                "pose library length",
                end,
                format!("file is {} bytes, its tables end at {end}", data.len()),
            ));
        }
        Ok(PoseLibrary {
            point_count,
            node_count,
            residual_ab_scale,
            residual_d_scale,
            poses,
        })
    }

    pub fn find(&self, name: &str) -> Option<usize> {
        self.poses.iter().position(|p| p.name == name)
    }
}
