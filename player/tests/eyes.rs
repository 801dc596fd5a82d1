//! The eyes in close-ups through the real pipeline: the iris and pupil
//! show dark inside the white (the cornea in front of them left out), and
//! a gaze, from a pose's eye turn or a capture take's eye-look shapes,
//! moves them.

use crate::common;

use common::*;
use glam::{Vec2, Vec3, Vec4};
use lianpu_format::features::Part;
use lianpu_player::library::Character;
use lianpu_player::offscreen::{self, Shot};
use lianpu_player::scene;
use lianpu_render::Target;

const W: u32 = 480;
const H: u32 = 270;
const ZOOM: f32 = 3.0;

/// The eye's centre (the mean of its feature points) and its radius (half
/// their width), in model space.
fn eye_ball(ch: &Character, part: Part) -> (Vec3, f32) {
    let points: Vec<Vec3> = ch
        .features
        .regions
        .iter()
        .filter(|r| r.part == part)
        .flat_map(|r| r.points)
        .map(|p| Vec3::from(ch.features.points[p as usize].position))
        .collect();
    assert!(
        !points.is_empty(),
        "{}: no feature points on {part:?}",
        ch.entry.id
    );
    let mean = points.iter().sum::<Vec3>() / points.len() as f32;
    let (lo, hi) = points.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| {
        (lo.min(p.x), hi.max(p.x))
    });
    (mean, 0.5 * (hi - lo))
}

/// Where model point `p` lands in the close-up, in pixels.
fn on_screen(ch: &Character, p: Vec3) -> Vec2 {
    let camera = scene::framing(ch.head, [0.0; 3], ZOOM, W, H);
    let c = camera.view_proj * Vec4::new(p.x, p.y, p.z, 1.0);
    let ndc = c.truncate() / c.w;
    Vec2::new(
        (ndc.x * 0.5 + 0.5) * W as f32,
        (0.5 - ndc.y * 0.5) * H as f32,
    )
}

fn luminance(rgba: &[u8], x: i32, y: i32) -> f32 {
    let (x, y) = (x.clamp(0, W as i32 - 1), y.clamp(0, H as i32 - 1));
    let p = &rgba[(y as usize * W as usize + x as usize) * 4..][..3];
    0.2126 * p[0] as f32 + 0.7152 * p[1] as f32 + 0.0722 * p[2] as f32
}

const WHITE: f32 = 150.0;
const DARK: f32 = 80.0;

/// The iris in an eye's opening: over the rows `half_h` above and below
/// `at`, within `half_w` either side, the longest run of dark pixels with
/// white on both ends, no longer than `longest` (an iris, not the lid
/// between Bao Zheng's white eye paint and the white of his eye). Returns the run's centre and length in pixels
/// (length 0: white eyes).
fn iris_run(rgba: &[u8], at: Vec2, half_w: f32, half_h: f32, longest: f32) -> (f32, f32) {
    let (x0, x1) = ((at.x - half_w) as i32, (at.x + half_w) as i32);
    let mut best = (at.x, 0.0);
    for y in (at.y - half_h) as i32..=(at.y + half_h) as i32 {
        // (where the last white pixel was, where the dark run began)
        let (mut white_at, mut dark_from) = (None, None);
        for x in x0..=x1 {
            let l = luminance(rgba, x, y);
            if l > WHITE {
                if let (Some(_), Some(s)) = (white_at, dark_from) {
                    let len = (x - s) as f32;
                    if len > best.1 && len <= longest {
                        best = ((s + x - 1) as f32 / 2.0, len);
                    }
                }
                white_at = Some(x);
                dark_from = None;
            } else if l < DARK {
                if white_at.is_some() && dark_from.is_none() {
                    dark_from = Some(x);
                }
            } else {
                // Neither: the run is not one colour's.
                dark_from = None;
                white_at = None;
            }
        }
    }
    best
}

/// Whether a pixel has the iris's brown (about #2b1b12, lit): green about
/// 0.6 of red, blue under 0.65 of it, and dark. Not the black of Bao
/// Zheng's face, the ink's near-black, nor red or gold paint.
fn is_iris(rgba: &[u8], x: i32, y: i32) -> bool {
    let (x, y) = (x.clamp(0, W as i32 - 1), y.clamp(0, H as i32 - 1));
    let p = &rgba[(y as usize * W as usize + x as usize) * 4..][..3];
    let [r, g, b] = [p[0], p[1], p[2]].map(f32::from);
    (25.0..150.0).contains(&r)
        && g > 0.45 * r
        && g < 0.85 * r
        && b < 0.65 * r
        && luminance(rgba, x, y) < 110.0
}

/// The centroid of the iris-brown pixels within `half_w` either side of
/// `at` and `half_h` above and below, and how many there are.
fn iris_centroid(rgba: &[u8], at: Vec2, half_w: f32, half_h: f32) -> (Vec2, usize) {
    let (mut sum, mut n) = (Vec2::ZERO, 0usize);
    for y in (at.y - half_h) as i32..=(at.y + half_h) as i32 {
        for x in (at.x - half_w) as i32..=(at.x + half_w) as i32 {
            if is_iris(rgba, x, y) {
                sum += Vec2::new(x as f32, y as f32);
                n += 1;
            }
        }
    }
    (sum / n.max(1) as f32, n)
}

fn close_up(rig: &Rig, ch: &Character, pose: &str) -> Vec<u8> {
    let mut face = rig.face(ch, "classic");
    let target = Target::new(&rig.gpu, &rig.renderer, W, H);
    let shot = Shot {
        weights: ch.parse_pose(pose).unwrap(),
        zoom: ZOOM,
        ..Shot::default()
    };
    let (rgba, _) =
        offscreen::render(&rig.gpu, &rig.renderer, &mut face, ch, &shot, &target).unwrap();
    rgba
}

/// Fails on white eyes (the cornea drawn over the iris): the row across
/// the eye was white from corner to corner.
#[test]
fn the_iris_shows_and_a_gaze_moves_it() {
    let rig = rig();
    // The eye's place and size in the close-up (from its feature points).
    let eye = |ch: &Character, part: Part| {
        let (centre, radius) = eye_ball(ch, part);
        let at = on_screen(ch, centre);
        let r_px = on_screen(ch, centre + Vec3::X * radius).x - at.x;
        assert!(
            r_px > 8.0,
            "{} {part:?}: the eye is {r_px} px in radius",
            ch.entry.id
        );
        (at, r_px)
    };
    // Where the iris is: its brown's centroid in the eye's opening.
    let iris_x = |ch: &Character, part: Part, rgba: &[u8], what: &str| {
        let (at, r_px) = eye(ch, part);
        let (c, n) = iris_centroid(rgba, at, 1.3 * r_px, 0.4 * r_px);
        assert!(
            n as f32 > 0.15 * r_px * r_px,
            "{} {part:?} {what}: {n} iris pixels",
            ch.entry.id
        );
        (c.x, r_px)
    };
    for id in ["guan-yu", "bao-zheng", "cao-cao", "sun-wukong"] {
        let ch = rig.character(id);
        let neutral = close_up(&rig, &ch, "");
        let left = close_up(&rig, &ch, "look_left");
        keep_picture(&format!("eyes-{id}"), W, H, &neutral);
        keep_picture(&format!("eyes-{id}-look-left"), W, H, &left);
        for part in [Part::EyeLeft, Part::EyeRight] {
            let (at, r_px) = eye(&ch, part);
            let (_, len) = iris_run(&neutral, at, 1.3 * r_px, 0.25 * r_px, 1.4 * r_px);
            eprintln!("{id} {part:?}: a dark iris {len} px across between whites (eye radius {r_px:.1} px)");
            // The iris is about half the eyeball's width.
            assert!(
                len > 0.3 * r_px,
                "{id} {part:?}: no iris between the whites ({len} px dark of a {r_px:.0} px radius)"
            );
            let (before, _) = iris_x(&ch, part, &neutral, "neutral");
            let (after, _) = iris_x(&ch, part, &left, "looking left");
            let moved = after - before;
            eprintln!("{id} {part:?}: looking left moved the iris {moved:.1} px");
            // The subject's left is the viewer's right. A 25 degree turn
            // moves the iris by about 0.4 of the eyeball's radius.
            assert!(
                moved > 0.15 * r_px,
                "{id} {part:?}: looking left moved the iris {moved:.1} px (the eye is {r_px:.0} px in radius)"
            );
        }
    }
    // A capture take's eye-look shapes turn the eyes too (the rig's own
    // eye-look shapes move only the lids).
    let ch = rig.character("bao-zheng");
    let neutral = close_up(&rig, &ch, "");
    let right = close_up(&rig, &ch, "shape_eyeLookIn_L=1,shape_eyeLookOut_R=1");
    keep_picture("eyes-bao-zheng-take-look-right", W, H, &right);
    for part in [Part::EyeLeft, Part::EyeRight] {
        let (before, r_px) = iris_x(&ch, part, &neutral, "neutral");
        let (after, _) = iris_x(&ch, part, &right, "the take looking right");
        let moved = after - before;
        eprintln!("bao-zheng {part:?}: the take's look right moved the iris {moved:.1} px");
        assert!(moved < -0.15 * r_px, "{part:?}: moved {moved:.1} px");
    }
    assert_eq!(rig.gpu.error_count(), 0);
}
