//! The splat shapes a viewer can switch between at run time.

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shape {
    /// A camera-facing square.
    Square,
    /// A camera-facing disc.
    Round,
    /// A square in the surface's tangent plane (oriented by the normal).
    Quad,
    /// A camera-facing triangle around the disc.
    Triangle,
    /// A soft Gaussian, blended and normalised so overlaps do not brighten.
    Gaussian,
    /// A lit sphere with a highlight and true per-pixel depth.
    Sphere,
}

impl Shape {
    pub const ALL: [Shape; 6] = [
        Shape::Square,
        Shape::Round,
        Shape::Quad,
        Shape::Triangle,
        Shape::Gaussian,
        Shape::Sphere,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Shape::Square => "square",
            Shape::Round => "round",
            Shape::Quad => "quad",
            Shape::Triangle => "triangle",
            Shape::Gaussian => "gaussian",
            Shape::Sphere => "sphere",
        }
    }

    /// The next shape, for a "shape" button that cycles.
    pub fn next(self) -> Shape {
        let i = Shape::ALL.iter().position(|&s| s == self).unwrap_or(0);
        Shape::ALL[(i + 1) % Shape::ALL.len()]
    }

    /// The compute rasteriser draws this shape's footprint as the raster
    /// draw does (a square, a camera-facing disc, a sphere, a Gaussian).
    /// A quad in the surface's plane and the triangle it does not: theirs
    /// stay with the raster draw whatever the hybrid path asks.
    pub fn drawn_in_compute(self) -> bool {
        !matches!(self, Shape::Quad | Shape::Triangle)
    }

    /// The number the splat shader knows this shape by.
    pub(crate) fn code(self) -> u32 {
        match self {
            Shape::Square => 0,
            Shape::Round => 1,
            Shape::Quad => 2,
            Shape::Triangle => 3,
            Shape::Gaussian => 4,
            Shape::Sphere => 5,
        }
    }
}

impl std::str::FromStr for Shape {
    type Err = String;
    fn from_str(s: &str) -> Result<Shape, String> {
        Shape::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                format!(
                    "no splat shape {s:?}; the shapes are {}",
                    Shape::ALL.map(Shape::name).join(", ")
                )
            })
    }
}

impl std::fmt::Display for Shape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
