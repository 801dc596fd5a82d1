//! The feature table: feature points (FFP), feature regions (FFR, triangles
//! of three FFPs) and the names of the action units the regions belong to.

use crate::action_units::ACTION_UNITS;
use crate::bytes::{put_name, read_name, slice_at, table_len, Bytes, Put};
use crate::FormatError;

pub const MAGIC: [u8; 4] = *b"LPFT";
pub const VERSION: u16 = 1;
pub const HEADER_LEN: usize = 32;
pub const FFP_LEN: usize = 24;
pub const FFR_LEN: usize = 8;
pub const NAME_LEN: usize = 24;
pub const MAX_FFP: u32 = 0xFFFF;

/// Which separate piece of the rig a region lies on. Samples bind only to
/// regions of their own part, so the teeth never follow the lips, and the
/// lower jaw's pieces never share a region with the upper jaw's.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Part {
    Skin = 0,
    UpperGums = 1,
    UpperTeeth = 2,
    EyeLeft = 3,
    EyeRight = 4,
    LowerTeeth = 5,
    LowerGumsTongue = 6,
}

impl Part {
    pub const ALL: [Part; 7] = [
        Part::Skin,
        Part::UpperGums,
        Part::UpperTeeth,
        Part::EyeLeft,
        Part::EyeRight,
        Part::LowerTeeth,
        Part::LowerGumsTongue,
    ];

    pub fn from_u8(v: u8) -> Option<Part> {
        Part::ALL.get(v as usize).copied()
    }

    pub fn name(self) -> &'static str {
        match self {
            Part::Skin => "skin",
            Part::UpperGums => "upper_gums",
            Part::UpperTeeth => "upper_teeth",
            Part::EyeLeft => "eye_left",
            Part::EyeRight => "eye_right",
            Part::LowerTeeth => "lower_teeth",
            Part::LowerGumsTongue => "lower_gums_tongue",
        }
    }

    /// The part of the same piece that rides on the lower jaw.
    pub fn lower(self) -> Part {
        match self {
            Part::UpperGums => Part::LowerGumsTongue,
            Part::UpperTeeth => Part::LowerTeeth,
            p => p,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeaturePoint {
    pub position: [f32; 3],
    pub normal: [f32; 3],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeatureRegion {
    pub points: [u16; 3],
    pub action_unit: u8,
    pub part: Part,
}

#[derive(Clone, Debug, PartialEq)]
pub struct FeatureTable {
    pub points: Vec<FeaturePoint>,
    pub regions: Vec<FeatureRegion>,
    pub action_units: Vec<String>,
}

impl FeatureTable {
    pub fn encode(&self) -> Vec<u8> {
        let au_off = HEADER_LEN;
        let ffp_off = au_off + self.action_units.len() * NAME_LEN;
        let ffr_off = ffp_off + self.points.len() * FFP_LEN;
        let mut out = Vec::with_capacity(ffr_off + self.regions.len() * FFR_LEN);
        out.extend_from_slice(&MAGIC);
        out.put_u16(VERSION);
        out.put_u16(HEADER_LEN as u16);
        out.put_u32(self.points.len() as u32);
        out.put_u32(self.regions.len() as u32);
        out.put_u32(self.action_units.len() as u32);
        out.put_u32(au_off as u32);
        out.put_u32(ffp_off as u32);
        out.put_u32(ffr_off as u32);
        for n in &self.action_units {
            put_name(&mut out, n, NAME_LEN);
        }
        for p in &self.points {
            out.put_vec3(p.position);
            out.put_vec3(p.normal);
        }
        for r in &self.regions {
            for i in r.points {
                out.put_u16(i);
            }
            out.put_u8(r.action_unit);
            out.put_u8(r.part as u8);
        }
        out
    }

    pub fn parse(data: &[u8]) -> Result<Self, FormatError> {
        let mut b = Bytes::new(data);
        b.file_header(MAGIC, VERSION, HEADER_LEN, "feature table")?;
        let ffp_count = b.u32("feature point count")?;
        let ffr_count = b.u32("feature region count")?;
        let au_count = b.u32("action unit count")?;
        let au_off = b.u32("action unit offset")?;
        let ffp_off = b.u32("feature point offset")?;
        let ffr_off = b.u32("feature region offset")?;
        if au_count as usize != ACTION_UNITS.len() {
            return Err(FormatError::invalid(
                "action unit count",
                16,
                format!("{au_count}, version 1 has {}", ACTION_UNITS.len()),
            ));
        }
        if !(3..=MAX_FFP).contains(&ffp_count) {
            return Err(FormatError::invalid(
                "feature point count",
                8,
                format!("{ffp_count}, must be 3 to {MAX_FFP}"),
            ));
        }
        if ffr_count == 0 || ffr_count > 0xFFFF {
            return Err(FormatError::invalid(
                "feature region count",
                12,
                format!("{ffr_count}, must be 1 to 65535"),
            ));
        }
        let mut aus = slice_at(
            data,
            au_off,
            table_len(au_count, NAME_LEN, "action units")?,
            "action units",
        )?;
        let mut action_units = Vec::with_capacity(au_count as usize);
        for _ in 0..au_count {
            action_units.push(read_name(&mut aus, NAME_LEN, "action unit name")?);
        }
        let mut ps = slice_at(
            data,
            ffp_off,
            table_len(ffp_count, FFP_LEN, "feature points")?,
            "feature points",
        )?;
        let mut points = Vec::with_capacity(ffp_count as usize);
        for _ in 0..ffp_count {
            points.push(FeaturePoint {
                position: ps.vec3("feature point position")?,
                normal: ps.vec3("feature point normal")?,
            });
        }
        let mut rs = slice_at(
            data,
            ffr_off,
            table_len(ffr_count, FFR_LEN, "feature regions")?,
            "feature regions",
        )?;
        let mut regions = Vec::with_capacity(ffr_count as usize);
        for r in 0..ffr_count {
            let at = rs.offset();
            let pts = [
                rs.u16("region point")?,
                rs.u16("region point")?,
                rs.u16("region point")?,
            ];
            let action_unit = rs.u8("region action unit")?;
            let part_raw = rs.u8("region part")?;
            let bad = |reason: String| {
                Err(FormatError::invalid(
                    "feature region",
                    at,
                    format!("region {r}: {reason}"),
                ))
            };
            if pts.iter().any(|&p| p as u32 >= ffp_count) {
                return bad(format!("points {pts:?} outside {ffp_count} feature points"));
            }
            if pts[0] == pts[1] || pts[1] == pts[2] || pts[0] == pts[2] {
                return bad(format!("points {pts:?} repeat"));
            }
            if action_unit as u32 >= au_count {
                return bad(format!("action unit {action_unit}"));
            }
            let Some(part) = Part::from_u8(part_raw) else {
                return bad(format!("unknown part {part_raw}"));
            };
            regions.push(FeatureRegion {
                points: pts,
                action_unit,
                part,
            });
        }
        if rs.offset() != data.len() {
            return Err(FormatError::invalid(
                "feature table length",
                rs.offset(),
                format!(
                    "{} bytes after the regions",
                    data.len() as i64 - rs.offset() as i64
                ),
            ));
        }
        Ok(FeatureTable {
            points,
            regions,
            action_units,
        })
    }
}
