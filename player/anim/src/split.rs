//! A split face at run time: the left half of the picture in one colour
//! scheme, the right in another, chosen per node from where it sits on the
//! neutral face (so the line does not wander as the face moves).

use glam::Vec3;

/// For each node, whether its neutral centre lies on the viewer's left of
/// the face's midline (`midline_x`, model x grows to the viewer's right).
pub fn viewer_left(neutral_spheres: &[(Vec3, f32)], midline_x: f32) -> Vec<bool> {
    neutral_spheres
        .iter()
        .map(|(c, _)| c.x < midline_x)
        .collect()
}

/// Colour column bytes (4 per node) taking `left` where `is_left` holds and
/// `right` elsewhere.
pub fn split_colours(left: &[u8], right: &[u8], is_left: &[bool]) -> Vec<u8> {
    left.chunks_exact(4)
        .zip(right.chunks_exact(4))
        .zip(is_left)
        .flat_map(|((l, r), &side)| if side { l } else { r }.to_vec())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_node_takes_its_side() {
        let spheres = [
            (Vec3::new(-1.0, 0.0, 0.0), 1.0),
            (Vec3::new(2.0, 0.0, 0.0), 1.0),
            (Vec3::new(0.4, 0.0, 0.0), 1.0),
        ];
        let left = viewer_left(&spheres, 0.5);
        assert_eq!(left, [true, false, true]);
        let a = [1, 1, 1, 255, 2, 2, 2, 255, 3, 3, 3, 255];
        let b = [9, 9, 9, 255, 8, 8, 8, 255, 7, 7, 7, 255];
        assert_eq!(
            split_colours(&a, &b, &left),
            [1, 1, 1, 255, 8, 8, 8, 255, 3, 3, 3, 255]
        );
    }
}
