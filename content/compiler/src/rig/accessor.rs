//! A vertex attribute read as floats, from every component type glTF 2.0
//! allows for it, and those KHR_mesh_quantization adds (exporters such as
//! gltfpack write positions as 16-bit integers with the scale in the node,
//! normals as normalised bytes). The `gltf` crate's own readers take every
//! such accessor as 32-bit floats, whatever it says it holds.

use gltf::accessor::{DataType, Dimensions, Item, Iter};

/// What an accessor is for: each allows its own component types.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Attribute {
    Position,
    Normal,
    TexCoord,
    /// A morph target's POSITION: deltas.
    TargetPosition,
}

use DataType::{F32, I16, I8, U16, U8};

/// Floats, and 8- and 16-bit integers, normalised or not: what
/// KHR_mesh_quantization allows positions and texture coordinates.
const ANY_8_OR_16_BIT: &[(DataType, bool)] = &[
    (F32, false),
    (I8, false),
    (I8, true),
    (U8, false),
    (U8, true),
    (I16, false),
    (I16, true),
    (U16, false),
    (U16, true),
];

impl Attribute {
    /// (component type, normalised) pairs glTF 2.0 allows (3.7.2.1,
    /// 3.7.2.2), and with KHR_mesh_quantization.
    fn allows(self, quantized: bool) -> &'static [(DataType, bool)] {
        match (self, quantized) {
            (Attribute::TexCoord, false) => &[(F32, false), (U8, true), (U16, true)],
            (Attribute::Position | Attribute::Normal | Attribute::TargetPosition, false) => {
                &[(F32, false)]
            }
            (Attribute::Position | Attribute::TexCoord, true) => ANY_8_OR_16_BIT,
            (Attribute::Normal, true) => &[(F32, false), (I8, true), (I16, true)],
            // Deltas are signed: plain or normalised BYTE and SHORT (the
            // extension's table for morph target POSITION; gltfpack writes
            // plain SHORT, in the units of its quantised positions).
            (Attribute::TargetPosition, true) => &[
                (F32, false),
                (I8, false),
                (I8, true),
                (I16, false),
                (I16, true),
            ],
        }
    }

    fn dimensions(self) -> Dimensions {
        match self {
            Attribute::TexCoord => Dimensions::Vec2,
            _ => Dimensions::Vec3,
        }
    }
}

fn type_name(t: DataType, normalized: bool) -> String {
    let name = match t {
        I8 => "BYTE",
        U8 => "UNSIGNED_BYTE",
        I16 => "SHORT",
        U16 => "UNSIGNED_SHORT",
        DataType::U32 => "UNSIGNED_INT",
        F32 => "FLOAT",
    };
    if normalized {
        format!("normalised {name}")
    } else {
        name.to_owned()
    }
}

/// Why an attribute cannot be read.
#[derive(Debug, PartialEq)]
pub enum Unreadable {
    /// A type the specification does not allow here, said in its words.
    Type(String),
    /// Its bytes lie outside its buffer view or buffer.
    OutOfBuffer,
}

/// One component as a float: a normalised integer maps to [-1, 1] or
/// [0, 1] (3.11), any other integer is its value.
trait Component: Item + Copy {
    fn float(self, normalized: bool) -> f32;
}

macro_rules! component {
    ($t:ty, signed) => {
        impl Component for $t {
            fn float(self, normalized: bool) -> f32 {
                if normalized {
                    (self as f32 / <$t>::MAX as f32).max(-1.0)
                } else {
                    self as f32
                }
            }
        }
    };
    ($t:ty, unsigned) => {
        impl Component for $t {
            fn float(self, normalized: bool) -> f32 {
                if normalized {
                    self as f32 / <$t>::MAX as f32
                } else {
                    self as f32
                }
            }
        }
    };
}
component!(i8, signed);
component!(i16, signed);
component!(u8, unsigned);
component!(u16, unsigned);

impl Component for f32 {
    fn float(self, _: bool) -> f32 {
        self
    }
}

/// Reads `$a` as rows of `$n` components of whichever type it holds.
macro_rules! rows {
    ($a:expr, $get:expr, $n:literal) => {{
        fn read<'a, 's, T: Component>(
            a: &gltf::Accessor<'a>,
            get: &impl Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
        ) -> Option<Vec<[f32; $n]>> {
            let normalized = a.normalized();
            Iter::<[T; $n]>::new(a.clone(), get)
                .map(|it| it.map(|v| v.map(|c| c.float(normalized))).collect())
        }
        match $a.data_type() {
            F32 => read::<f32>($a, $get),
            I8 => read::<i8>($a, $get),
            U8 => read::<u8>($a, $get),
            I16 => read::<i16>($a, $get),
            U16 => read::<u16>($a, $get),
            DataType::U32 => None,
        }
    }};
}

/// Refuses a type `attribute` does not allow (`quantized`: the file
/// requires KHR_mesh_quantization).
fn check(a: &gltf::Accessor, attribute: Attribute, quantized: bool) -> Result<(), Unreadable> {
    let (t, normalized, dims) = (a.data_type(), a.normalized(), a.dimensions());
    let allowed = attribute.allows(quantized);
    if dims == attribute.dimensions() && allowed.contains(&(t, normalized)) {
        return Ok(());
    }
    let list: Vec<String> = allowed.iter().map(|&(t, n)| type_name(t, n)).collect();
    let (rules, more) = if quantized {
        ("glTF 2.0 with KHR_mesh_quantization", "")
    } else {
        (
            "glTF 2.0",
            " (more with KHR_mesh_quantization, which the file does not require)",
        )
    };
    Err(Unreadable::Type(format!(
        "is {} {dims:?}; {rules} allows {:?} of {}{more}",
        type_name(t, normalized),
        attribute.dimensions(),
        list.join(", ")
    )))
}

/// No view and no sparse values: all zeros (3.6.2.1), as exporters write
/// morph targets that leave a part still.
fn zeros(a: &gltf::Accessor) -> bool {
    a.view().is_none() && a.sparse().is_none()
}

macro_rules! attribute_reader {
    ($name:ident, $n:literal, $doc:literal) => {
        #[doc = $doc]
        pub fn $name<'a, 's>(
            a: &gltf::Accessor<'a>,
            attribute: Attribute,
            quantized: bool,
            get: &impl Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
        ) -> Result<Vec<[f32; $n]>, Unreadable> {
            check(a, attribute, quantized)?;
            if zeros(a) {
                return Ok(vec![[0.0; $n]; a.count()]);
            }
            rows!(a, get, $n).ok_or(Unreadable::OutOfBuffer)
        }
    };
}
attribute_reader!(
    vec3,
    3,
    "A VEC3 attribute (`quantized`: the file requires KHR_mesh_quantization)."
);
attribute_reader!(vec2, 2, "A VEC2 attribute, as `vec3`.");

/// A custom SCALAR attribute of whole numbers, such as an exporter's
/// `_SOURCE_INDEX` (each vertex's index in the mesh it was converted
/// from): plain unsigned integers, or floats that hold whole numbers.
/// None when it holds anything else or lies outside its buffer.
pub fn whole_numbers<'a, 's>(
    a: &gltf::Accessor<'a>,
    get: &impl Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
) -> Option<Vec<u32>> {
    fn read<'a, 's, T: Item + Copy + Into<f64>>(
        a: &gltf::Accessor<'a>,
        get: &impl Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
    ) -> Option<Vec<u32>> {
        Iter::<T>::new(a.clone(), get)?
            .map(|v| {
                let v: f64 = v.into();
                (v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64).then_some(v as u32)
            })
            .collect()
    }
    if a.dimensions() != Dimensions::Scalar || a.normalized() || zeros(a) {
        return None;
    }
    match a.data_type() {
        U8 => read::<u8>(a, get),
        U16 => read::<u16>(a, get),
        DataType::U32 => read::<u32>(a, get),
        F32 => read::<f32>(a, get),
        I8 | I16 => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalised_integers_map_as_the_specification_says() {
        // 3.11: signed max(c / (2^(b-1) - 1), -1), unsigned c / (2^b - 1).
        assert_eq!((-128i8).float(true), -1.0);
        assert_eq!((-127i8).float(true), -1.0);
        assert_eq!(127i8.float(true), 1.0);
        assert_eq!((-32768i16).float(true), -1.0);
        assert_eq!(16384i16.float(true), 16384.0 / 32767.0);
        assert_eq!(255u8.float(true), 1.0);
        assert_eq!(65535u16.float(true), 1.0);
        // Not normalised: the integer's value (the node's scale applies).
        assert_eq!((-300i16).float(false), -300.0);
        assert_eq!(65535u16.float(false), 65535.0);
    }

    #[test]
    fn each_attribute_allows_its_types() {
        assert!(Attribute::TexCoord.allows(false).contains(&(U16, true)));
        assert!(!Attribute::Position.allows(false).contains(&(U16, false)));
        assert!(Attribute::Position.allows(true).contains(&(U16, false)));
        assert!(!Attribute::Normal.allows(true).contains(&(I16, false)));
        assert!(Attribute::TargetPosition.allows(true).contains(&(I8, true)));
        // KHR_mesh_quantization's table: plain SHORT deltas (gltfpack's),
        // never unsigned ones, and neither without the extension.
        assert!(Attribute::TargetPosition
            .allows(true)
            .contains(&(I16, false)));
        assert!(!Attribute::TargetPosition
            .allows(true)
            .contains(&(U16, false)));
        assert!(!Attribute::TargetPosition
            .allows(false)
            .contains(&(I16, false)));
    }
}
