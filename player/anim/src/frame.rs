//! A feature region's triangle and the affine coordinates of the design:
//! `P = alpha*A + beta*B + (1 - alpha - beta)*C + d*N`.

use glam::{DVec3, Mat3, Vec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub a: Vec3,
    pub b: Vec3,
    pub c: Vec3,
    /// Unit normal of (A - C) x (B - C).
    pub n: Vec3,
}

impl Frame {
    pub fn new(a: Vec3, b: Vec3, c: Vec3) -> Frame {
        Frame {
            a,
            b,
            c,
            n: (a - c).cross(b - c).normalize_or_zero(),
        }
    }

    /// Model position of affine coordinates (alpha, beta, d).
    pub fn to_model(&self, l: Vec3) -> Vec3 {
        l.x * self.a + l.y * self.b + (1.0 - l.x - l.y) * self.c + l.z * self.n
    }

    /// Affine coordinates of a model position. In f64: thin regions make the
    /// 2x2 solve ill-conditioned, and stored coordinates must map back.
    pub fn to_local(&self, p: Vec3) -> Vec3 {
        let (p, a, b, c, n) = (
            p.as_dvec3(),
            self.a.as_dvec3(),
            self.b.as_dvec3(),
            self.c.as_dvec3(),
            self.n.as_dvec3(),
        );
        let d = (p - c).dot(n);
        let q: DVec3 = p - d * n - c;
        let (e1, e2) = (a - c, b - c);
        let (g11, g12, g22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
        let det = g11 * g22 - g12 * g12;
        let (r1, r2) = (q.dot(e1), q.dot(e2));
        let alpha = (g22 * r1 - g12 * r2) / det;
        let beta = (g11 * r2 - g12 * r1) / det;
        Vec3::new(alpha as f32, beta as f32, d as f32)
    }

    /// The linear part of the map taking this frame onto `other`
    /// (model space to model space; the translation follows from C).
    pub fn linear_to(&self, other: &Frame) -> Mat3 {
        let from = Mat3::from_cols(self.a - self.c, self.b - self.c, self.n);
        let to = Mat3::from_cols(other.a - other.c, other.b - other.c, other.n);
        to * from.inverse()
    }

    /// Largest singular value of `linear_to(other)`: how much a sphere may
    /// grow under the deformation. Scaling radii by it keeps every child
    /// sphere inside its parent.
    pub fn stretch_to(&self, other: &Frame) -> f32 {
        largest_singular_value(self.linear_to(other))
    }
}

pub fn largest_singular_value(m: Mat3) -> f32 {
    let ata = m.transpose() * m;
    // Power iteration from three starts: plenty for a 3x3 symmetric matrix,
    // and no start is orthogonal to the top eigenvector for all three.
    let mut best = 0.0f32;
    for start in [Vec3::X, Vec3::Y, Vec3::Z] {
        let mut v = start;
        for _ in 0..24 {
            v = (ata * v).normalize_or_zero();
        }
        best = best.max((ata * v).length().sqrt());
    }
    if best.is_finite() {
        best
    } else {
        f32::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_and_model_are_inverse() {
        let f = Frame::new(
            Vec3::new(1.0, 0.0, 0.2),
            Vec3::new(0.1, 1.2, 0.0),
            Vec3::new(-0.3, -0.2, 0.1),
        );
        for l in [
            Vec3::new(0.2, 0.3, 0.05),
            Vec3::new(-0.5, 1.4, -0.2),
            Vec3::new(1.0, 0.0, 0.0),
        ] {
            assert!(f.to_local(f.to_model(l)).distance(l) < 1e-5);
        }
    }

    #[test]
    fn stretch_is_the_scale_of_a_similarity() {
        let f = Frame::new(Vec3::X, Vec3::Y, Vec3::ZERO);
        let g = Frame::new(Vec3::X * 2.5, Vec3::Y * 2.5, Vec3::ZERO);
        assert!((f.stretch_to(&g) - 2.5).abs() < 1e-4);
        let rotated = Frame::new(Vec3::Y, -Vec3::X, Vec3::ZERO);
        assert!((f.stretch_to(&rotated) - 1.0).abs() < 1e-4);
        // A shear stretches by more than either axis scale.
        let sheared = Frame::new(Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::ZERO);
        assert!(f.stretch_to(&sheared) > 1.6);
    }
}
