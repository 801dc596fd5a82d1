//! Pictures through the real pipeline on the machine's GPU (lavapipe in
//! CI), read back and measured: golden images, scheme switches, culling,
//! holes, the Gaussian's normalisation, streaming, split faces and a lost
//! device.

use crate::common;

use common::*;
use lianpu_player::offscreen::{self, Shot};
use lianpu_render::{Face, FacePlan, Gpu, Renderer, Shape, SmallRaster, Target, OFFSCREEN_FORMAT};

const SIZE: u32 = 128;

fn shot(
    rig: &Rig,
    face: &mut Face,
    ch: &lianpu_player::library::Character,
    shot: &Shot,
    size: u32,
) -> (Vec<u8>, usize) {
    let target = Target::new(&rig.gpu, &rig.renderer, size, size);
    offscreen::render(&rig.gpu, &rig.renderer, face, ch, shot, &target).unwrap()
}

#[test]
fn golden_pictures_of_neutral_and_posed_faces() {
    let rig = rig();
    // The compute rasteriser's other way, on the same device: its own
    // pipelines, so its own faces and targets.
    let two_pass =
        Renderer::with_small_raster(&rig.gpu, OFFSCREEN_FORMAT, SmallRaster::DepthThenColour);
    assert_eq!(two_pass.small_raster(), SmallRaster::DepthThenColour);
    if rig.gpu.adapter_info.name.contains("llvmpipe") {
        // So that CI runs the one-pass way too.
        assert_eq!(
            rig.renderer.small_raster(),
            SmallRaster::Packed64,
            "lavapipe offers 64-bit atomics"
        );
    }
    type Case<'a> = (&'a str, &'a str, &'a str, &'a str, [f32; 3], Shape);
    let cases: [Case; 4] = [
        (
            "guan-yu-neutral",
            "guan-yu",
            "classic",
            "",
            [0.0; 3],
            Shape::Round,
        ),
        (
            "guan-yu-big-aah-turned",
            "guan-yu",
            "classic",
            "big_aah",
            [0.0, 25.0, 0.0],
            Shape::Round,
        ),
        (
            "cao-cao-smile-gaussian",
            "cao-cao",
            "classic",
            "smile_open=0.8",
            [0.0; 3],
            Shape::Gaussian,
        ),
        (
            "sun-wukong-sphere",
            "sun-wukong",
            "classic",
            "",
            [-10.0, 0.0, 0.0],
            Shape::Sphere,
        ),
    ];
    for (name, id, scheme, pose, rotation, shape) in cases {
        let ch = rig.character(id);
        let mut face = rig.face(&ch, scheme);
        let mut s = Shot {
            weights: ch.parse_pose(pose).unwrap(),
            rotation,
            shape,
            ..Shot::default()
        };
        let (rgba, _) = shot(&rig, &mut face, &ch, &s, SIZE);
        // Scored over the face: the background is most of the picture and
        // would hide a face gone dark.
        assert_golden(name, SIZE, SIZE, &rgba, is_face);
        // The hybrid path (splats up to 3 px across drawn in compute) looks
        // as the raster draw does: against the same golden.
        s.small_px = 3.0;
        let (hybrid, drawn) = shot(&rig, &mut face, &ch, &s, SIZE);
        let [large, small] = face.read_counts(&rig.gpu).unwrap();
        assert_eq!((large + small) as usize, drawn);
        // The Gaussian too: its small splats add to the same normalised
        // blend in compute.
        assert!(
            small > large,
            "{name}: only {small} of {drawn} splats were drawn in compute"
        );
        assert_golden_as(name, "hybrid", SIZE, SIZE, &hybrid, is_face);
        let mut face2 = rig.face_on(&rig.gpu, &two_pass, &ch, scheme);
        let target = Target::new(&rig.gpu, &two_pass, SIZE, SIZE);
        let (hybrid2, drawn2) =
            offscreen::render(&rig.gpu, &two_pass, &mut face2, &ch, &s, &target).unwrap();
        assert_eq!(drawn2, drawn, "{name}: the two ways drew different cuts");
        assert_golden_as(name, "hybrid-two-pass", SIZE, SIZE, &hybrid2, is_face);
        // The two ways differ only in how the winner's colour is stored
        // (10-bit square roots against half floats), and in which of two
        // splats at exactly the same depth wins.
        let off = hybrid
            .chunks_exact(4)
            .zip(hybrid2.chunks_exact(4))
            .filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| x.abs_diff(*y) > 3))
            .count();
        assert!(
            off * 200 <= (SIZE * SIZE) as usize,
            "{name}: {off} pixels differ between the one-pass and two-pass ways"
        );
    }
    assert_eq!(rig.gpu.error_count(), 0);
}

#[test]
fn a_scheme_switch_changes_colours_where_the_paint_differs_and_nowhere_else() {
    let rig = rig();
    let ch = rig.character("guan-yu");
    let classic = ch.colours(&rig.pack, "classic").unwrap();
    // The compiled split face repaints one half: the other half keeps
    // classic's paint.
    let gold = ch.colours(&rig.pack, "split").unwrap();
    // A third column that marks, per node, whether the two paints differ:
    // drawn with the same geometry and light, it maps where they do.
    let marks: Vec<u8> = classic
        .chunks_exact(4)
        .zip(gold.chunks_exact(4))
        .flat_map(|(a, b)| {
            if a == b {
                [255, 255, 255, 255]
            } else {
                [0, 0, 255, 255]
            }
        })
        .collect();
    let mut face = rig.face(&ch, "classic");
    let s = Shot::default();
    let mut pictures = Vec::new();
    for column in [&classic, &gold, &marks] {
        face.set_colours(&rig.gpu, column);
        pictures.push(shot(&rig, &mut face, &ch, &s, SIZE).0);
    }
    let (a, b, m) = (&pictures[0], &pictures[1], &pictures[2]);
    let (mut same_paint, mut same_paint_changed, mut new_paint, mut new_paint_changed) =
        (0, 0, 0, 0);
    // Splats land in the list in the order the GPU's atomics give, so
    // where a same-paint splat overlaps a repainted one the blend at their
    // edge can differ from render to render: only pixels whose whole 3x3
    // neighbourhood is marked alike are judged.
    let side = SIZE as usize;
    let white = |i: usize| m[4 * i] > 20;
    let uniform = |i: usize| {
        let (x, y) = (i % side, i / side);
        (x.saturating_sub(1)..=(x + 1).min(side - 1))
            .flat_map(|nx| {
                (y.saturating_sub(1)..=(y + 1).min(side - 1)).map(move |ny| ny * side + nx)
            })
            .all(|j| white(j) == white(i))
    };
    for i in 0..(SIZE * SIZE) as usize {
        let px = |p: &Vec<u8>| [p[4 * i], p[4 * i + 1], p[4 * i + 2]];
        let mark = px(m);
        if !is_face(&mark) || !uniform(i) {
            continue;
        }
        let changed = px(a).iter().zip(px(b)).any(|(x, y)| x.abs_diff(y) > 2);
        if mark[0] > 20 {
            same_paint += 1;
            same_paint_changed += changed as usize;
        } else {
            new_paint += 1;
            new_paint_changed += changed as usize;
        }
    }
    assert!(
        new_paint > 500 && same_paint > 100,
        "{new_paint} repainted, {same_paint} unchanged pixels"
    );
    assert_eq!(
        same_paint_changed, 0,
        "pixels whose paint is the same in both schemes changed"
    );
    assert!(
        new_paint_changed * 10 >= new_paint * 9,
        "only {new_paint_changed} of {new_paint} repainted pixels changed"
    );
}

#[test]
fn a_close_up_culls_most_samples_and_shows_no_holes() {
    let rig = rig();
    let ch = rig.character("guan-yu");
    let mut face = rig.face(&ch, "classic");
    let whole = shot(&rig, &mut face, &ch, &Shot::default(), SIZE).1;
    let samples = ch.entry.samples as usize;
    for shape in Shape::ALL {
        let s = Shot {
            zoom: 6.0,
            shape,
            ..Shot::default()
        };
        let (rgba, drawn) = shot(&rig, &mut face, &ch, &s, SIZE);
        keep_picture(&format!("close-up-{shape}"), SIZE, SIZE, &rgba);
        assert!(
            drawn > 0 && drawn * 2 < samples,
            "{shape}: the close-up drew {drawn} of {samples} samples"
        );
        // The face fills the close-up; a hole is background framed by face
        // on all four sides within a few pixels.
        let face_px = |x: i32, y: i32| {
            (0..SIZE as i32).contains(&x)
                && (0..SIZE as i32).contains(&y)
                && is_face(&rgba[4 * (y as usize * SIZE as usize + x as usize)..])
        };
        let (mut covered, mut holes) = (0, 0);
        for y in 0..SIZE as i32 {
            for x in 0..SIZE as i32 {
                if face_px(x, y) {
                    covered += 1;
                    continue;
                }
                let framed = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .all(|&(dx, dy)| (1..=6).any(|k| face_px(x + dx * k, y + dy * k)));
                holes += framed as usize;
            }
        }
        assert!(
            covered * 10 > (SIZE * SIZE) as usize * 8,
            "{shape}: the close-up covers only {covered} pixels"
        );
        assert!(
            holes * 500 < covered,
            "{shape}: {holes} holes in {covered} face pixels"
        );
    }
    assert!(whole > samples / 2, "the whole face drew only {whole}");
    assert_eq!(rig.gpu.error_count(), 0);
}

fn mean_face_luminance(rgba: &[u8]) -> f64 {
    let face: Vec<f64> = rgba
        .chunks_exact(4)
        .filter(|p| is_face(p))
        .map(|p| 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64)
        .collect();
    face.iter().sum::<f64>() / face.len().max(1) as f64
}

#[test]
fn every_shape_draws_the_face_and_the_gaussian_does_not_brighten_overlaps() {
    let rig = rig();
    let ch = rig.character("bao-zheng");
    let mut face = rig.face(&ch, "classic");
    let mut by_shape = Vec::new();
    for shape in Shape::ALL {
        // A coarse threshold: large splats that overlap a lot.
        let s = Shot {
            shape,
            threshold_px: 6.0,
            ..Shot::default()
        };
        let (rgba, _) = shot(&rig, &mut face, &ch, &s, SIZE);
        keep_picture(&format!("shape-{shape}"), SIZE, SIZE, &rgba);
        by_shape.push((shape, coverage(&rgba), mean_face_luminance(&rgba)));
    }
    let (_, round_cov, round_lum) = by_shape[1];
    for &(shape, cov, lum) in &by_shape {
        assert!(
            (cov - round_cov).abs() < 0.35 * round_cov,
            "{shape} covers {cov:.3} of the picture, round {round_cov:.3}"
        );
        assert!(
            lum > 0.5 * round_lum,
            "{shape} is too dark: {lum:.1} against {round_lum:.1}"
        );
    }
    // One grey for every node: where Gaussians overlap (everywhere inside
    // the face), a normalised blend stays that grey; a plain sum would be
    // several times brighter.
    face.set_colours(
        &rig.gpu,
        &[128u8, 128, 128, 255].repeat(ch.entry.nodes as usize),
    );
    let mut lum = |shape, threshold_px, small_px| {
        let s = Shot {
            shape,
            threshold_px,
            small_px,
            ..Shot::default()
        };
        mean_face_luminance(&shot(&rig, &mut face, &ch, &s, SIZE).0)
    };
    let (gauss, round) = (lum(Shape::Gaussian, 6.0, 0.0), lum(Shape::Round, 6.0, 0.0));
    assert!(
        gauss < round * 1.15 && gauss > round * 0.7,
        "grey face: Gaussian {gauss:.1}, round {round:.1}"
    );
    // A fine cut, most of it in compute: the two halves of the blend are
    // summed before the division, so it stays the same grey.
    let (fine, fine_hybrid) = (
        lum(Shape::Gaussian, 1.0, 0.0),
        lum(Shape::Gaussian, 1.0, 3.0),
    );
    assert!(
        (fine_hybrid - fine).abs() < 0.03 * fine,
        "grey face at 1 px: Gaussian {fine:.1}, with its small splats in compute {fine_hybrid:.1}"
    );
    assert_eq!(rig.gpu.error_count(), 0);
}

#[test]
fn a_streamed_face_shows_its_coarse_levels_first_then_the_same_cut() {
    let rig = rig();
    let ch = rig.character("guan-yu");
    let tree = rig.pack.tree(&ch.entry).unwrap();
    let colours = ch.colours(&rig.pack, "classic").unwrap();
    let mut whole = Face::new(&rig.gpu, &rig.renderer, &tree, &colours).unwrap();
    let (full_rgba, _) = shot(&rig, &mut whole, &ch, &Shot::default(), SIZE);
    let mut cut_whole = whole.read_cut(&rig.gpu).unwrap();
    cut_whole.sort_unstable();

    let plan = FacePlan::in_source(&tree, (*rig.pack.bytes).as_ref()).unwrap();
    let mut face = Face::streaming(
        &rig.gpu,
        &rig.renderer,
        plan,
        &colours,
        rig.pack.bytes.clone(),
        2000,
    )
    .unwrap();
    let (loaded, total) = face.loaded();
    assert!(
        loaded < total / 10,
        "{loaded} of {total} nodes loaded up front"
    );
    let (coarse, drawn) = shot(&rig, &mut face, &ch, &Shot::default(), SIZE);
    assert!(drawn > 0 && face.read_cut(&rig.gpu).unwrap().iter().all(|&n| n < loaded));
    assert!(
        coverage(&coarse) > 0.7 * coverage(&full_rgba),
        "the coarse face covers {:.3}, the whole {:.3}",
        coverage(&coarse),
        coverage(&full_rgba)
    );
    let mut steps = 0;
    while !face.stream(&rig.gpu, 20_000) {
        steps += 1;
        assert!(steps < 100);
    }
    assert!(steps > 1, "streamed in {steps} steps");
    shot(&rig, &mut face, &ch, &Shot::default(), SIZE);
    let mut cut = face.read_cut(&rig.gpu).unwrap();
    cut.sort_unstable();
    assert_eq!(cut, cut_whole, "once streamed, the cut is the whole tree's");
}

/// Pixels that differ at all between two pictures of one size.
fn differing_pixels(a: &[u8], b: &[u8]) -> usize {
    a.chunks_exact(4)
        .zip(b.chunks_exact(4))
        .filter(|(p, q)| p != q)
        .count()
}

#[test]
fn a_tree_split_across_buffers_draws_what_one_buffer_does() {
    // A device that binds 45% of the tree's node records in one buffer
    // (as lavapipe's 128 MiB holds half of a 16 M-sample tree): the
    // records lie in three chunks; the child offsets and colours, a third
    // of their size, still fit one.
    let rig = rig();
    let ch = rig.character("guan-yu");
    let tree = rig.pack.tree(&ch.entry).unwrap();
    let colours = ch.colours(&rig.pack, "classic").unwrap();
    let node_bytes = ch.entry.nodes as u64 * lianpu_format::tree::NODE_LEN as u64;
    let small_rig = Rig::with_binding_limit(rig.pack.clone(), node_bytes * 45 / 100);
    let (small, small_renderer) = (&small_rig.gpu, &small_rig.renderer);
    let chunk_nodes = (node_bytes * 45 / 100 / lianpu_format::tree::NODE_LEN as u64) as u32;
    let mut whole = rig.face(&ch, "classic");
    let plan = FacePlan::in_source(&tree, (*rig.pack.bytes).as_ref()).unwrap();
    // Streamed in steps that straddle the chunks' ends.
    let mut split = Face::streaming(
        small,
        small_renderer,
        plan,
        &colours,
        rig.pack.bytes.clone(),
        2000,
    )
    .unwrap();
    while !split.stream(small, 7_000) {}
    const SMALL_SIZE: u32 = 48;
    let target = Target::new(small, small_renderer, SMALL_SIZE, SMALL_SIZE);
    let mut deepest = 0;
    for (pose, rotation) in [("", [0.0; 3]), ("big_aah", [0.0, 30.0, 0.0])] {
        // A coarse cut: the small device's splat list holds what its
        // binding does, a sixth of the nodes.
        let s = Shot {
            weights: ch.parse_pose(pose).unwrap(),
            rotation,
            threshold_px: 3.0,
            ..Shot::default()
        };
        let (one, _) = shot(&rig, &mut whole, &ch, &s, SMALL_SIZE);
        let (chunked, _) =
            offscreen::render(small, small_renderer, &mut split, &ch, &s, &target).unwrap();
        let mut a = whole.read_cut(&rig.gpu).unwrap();
        let mut b = split.read_cut(small).unwrap();
        a.sort_unstable();
        b.sort_unstable();
        let only_one = a.iter().filter(|n| b.binary_search(n).is_err()).count();
        let only_split = b.iter().filter(|n| a.binary_search(n).is_err()).count();
        assert!(
            a == b,
            "pose {pose:?}: the cuts differ: {} and {} nodes, {only_one} only in one buffer's, {only_split} only in the split's (first {:?})",
            a.len(),
            b.len(),
            b.iter().find(|n| a.binary_search(n).is_err())
        );
        // Splats at exactly the same depth may land in another order.
        let off = differing_pixels(&one, &chunked);
        assert!(
            off * 100 <= (SMALL_SIZE * SMALL_SIZE) as usize,
            "pose {pose:?}: {off} pixels differ"
        );
        deepest = deepest.max(*b.last().unwrap());
    }
    assert!(
        deepest >= 2 * chunk_nodes,
        "the cut reached node {deepest}, not the third chunk (from {})",
        2 * chunk_nodes
    );
    assert_eq!(small.error_count(), 0);
}

#[test]
fn shapes_the_compute_rasteriser_cannot_draw_stay_with_the_raster_draw() {
    let rig = rig();
    let ch = rig.character("bao-zheng");
    let mut face = rig.face(&ch, "classic");
    for shape in Shape::ALL {
        let s = Shot {
            shape,
            small_px: 3.0,
            ..Shot::default()
        };
        let (rgba, drawn) = shot(&rig, &mut face, &ch, &s, SIZE);
        let [large, small] = face.read_counts(&rig.gpu).unwrap();
        assert_eq!((large + small) as usize, drawn);
        assert!(coverage(&rgba) > 0.05, "{shape}: no face");
        // A quad in the surface's plane and the triangle are not discs.
        let exact = !matches!(shape, Shape::Quad | Shape::Triangle);
        assert_eq!(shape.drawn_in_compute(), exact, "{shape}");
        if exact {
            assert!(small > 0, "{shape}: nothing was drawn in compute");
        } else {
            assert_eq!(small, 0, "{shape}: {small} splats were drawn in compute");
        }
    }
    assert_eq!(rig.gpu.error_count(), 0);
}

#[test]
fn a_picture_too_large_for_the_compute_rasteriser_is_drawn_by_the_raster_draw() {
    // A device whose bindings hold the tree's colours (4 bytes a node) but
    // not the compute rasteriser's 16 bytes a pixel at this size.
    let rig = rig();
    let ch = rig.character("guan-yu");
    let limit = 4 * ch.entry.nodes as u64;
    let small = Rig::with_binding_limit(rig.pack.clone(), limit);
    let (gpu, renderer) = (&small.gpu, &small.renderer);
    let side = ((limit / 16) as f64).sqrt() as u32 + 8;
    let target = Target::new(gpu, renderer, side, side);
    assert!(!target.attachments.raster_fits);
    let mut face = small.face(&ch, "classic");
    let lod = Shot {
        // Coarse: the device's splat list holds an eighth of the nodes.
        threshold_px: 12.0,
        ..Shot::default()
    };
    let (raster, drawn) = offscreen::render(gpu, renderer, &mut face, &ch, &lod, &target).unwrap();
    // A full list keeps whichever splats the atomics put first, a
    // different set each frame; only a cut that fits draws the same face.
    let capacity = face
        .splat_room()
        .expect("a splat list smaller than the tree");
    assert!(
        (drawn as u32) < capacity,
        "the cut ({drawn} splats) fills the splat list ({capacity})"
    );
    let hybrid = Shot {
        small_px: 3.0,
        ..lod
    };
    let (asked, _) = offscreen::render(gpu, renderer, &mut face, &ch, &hybrid, &target).unwrap();
    assert!(coverage(&asked) > 0.05);
    assert_eq!(
        face.read_counts(gpu).unwrap()[1],
        0,
        "splats went to compute"
    );
    // The same draw of the same cut; only splats at exactly the same depth
    // may land in another order (the cut appends with atomics).
    let off = differing_pixels(&asked, &raster);
    assert!(
        off * 100 <= (side * side) as usize,
        "{off} pixels of the hybrid frame differ from the raster draw's"
    );
    assert_eq!(gpu.error_count(), 0);
}

#[test]
fn a_split_face_made_at_run_time_has_each_scheme_on_its_side() {
    let rig = rig();
    let ch = rig.character("guan-yu");
    let mut face = rig.face(&ch, "classic/gold");
    let (rgba, _) = shot(&rig, &mut face, &ch, &Shot::default(), SIZE);
    keep_picture("split-classic-gold", SIZE, SIZE, &rgba);
    let red = |p: &[u8]| p[0] > 80 && p[0] as u32 > 2 * p[1] as u32;
    let gold = |p: &[u8]| p[0] > 80 && p[1] as u32 * 10 > p[0] as u32 * 6 && p[2] < p[1];
    let count = |x0: u32, x1: u32, f: &dyn Fn(&[u8]) -> bool| {
        (0..SIZE)
            .flat_map(|y| (x0..x1).map(move |x| (y * SIZE + x) as usize * 4))
            .filter(|&i| f(&rgba[i..i + 4]))
            .count()
    };
    let half = SIZE / 2;
    let (left_red, left_gold) = (count(0, half - 4, &red), count(0, half - 4, &gold));
    let (right_red, right_gold) = (count(half + 4, SIZE, &red), count(half + 4, SIZE, &gold));
    assert!(
        left_red > 10 * left_gold.max(1),
        "left: {left_red} red, {left_gold} gold"
    );
    assert!(
        right_gold > 10 * right_red.max(1),
        "right: {right_red} red, {right_gold} gold"
    );
    assert!(ch.colours(&rig.pack, "classic/nothing").is_err());
}

/// A split made at run time takes each node's colour from the side of the
/// subject's midline, model x = 0, its neutral centre lies on: where the
/// compiler's splits and a textured split face's pixels divide. It divided
/// at the root sphere's x, which a face's hair or a turned rig moves.
#[test]
fn a_split_made_at_run_time_divides_at_the_midline() {
    use lianpu_anim::pose::{self, Deformed};
    use lianpu_player::library::Character;
    let pack = demo_pack();
    for id in ["guan-yu", "bao-zheng"] {
        let (ch, tree) = Character::load_with_tree(&pack, id).unwrap();
        let rest = Deformed::new(&ch.features, &ch.poses, &ch.neutral, &[]).without_residuals();
        let spheres = pose::spheres(&tree, &rest, &ch.neutral);
        let schemes: Vec<&str> = ch.entry.schemes.iter().map(|s| s.id.as_str()).collect();
        let (a, b) = (schemes[0], schemes[1]);
        let (left, right) = (ch.colours(&pack, a).unwrap(), ch.colours(&pack, b).unwrap());
        let split = ch.colours(&pack, &format!("{a}/{b}")).unwrap();
        let (mut differ, mut wrong) = (0, 0);
        for (i, (centre, _)) in spheres.iter().enumerate() {
            let at = 4 * i..4 * i + 4;
            if left[at.clone()] == right[at.clone()] {
                continue;
            }
            differ += 1;
            // The viewer's left is the subject's right: model x below 0.
            let want = if centre.x < 0.0 { &left } else { &right };
            wrong += (split[at.clone()] != want[at]) as usize;
        }
        assert!(differ > 1000, "{id}: {a} and {b} differ at {differ} nodes");
        assert!(
            wrong == 0,
            "{id}: {wrong} of {differ} nodes on the wrong side of model x = 0 (the root sphere's x is {})",
            spheres[0].0.x
        );
    }
}

#[test]
fn a_lost_device_is_reported_and_a_new_one_draws() {
    let rig = rig();
    assert!(!rig.gpu.is_lost());
    rig.gpu.device.destroy();
    let _ = rig.gpu.wait();
    assert!(rig.gpu.is_lost(), "destroying the device reports it lost");
    let gpu = Gpu::new().unwrap();
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    let ch = rig.character("guan-yu");
    let mut face = rig.face_on(&gpu, &renderer, &ch, "classic");
    let target = Target::new(&gpu, &renderer, 64, 64);
    let (rgba, drawn) =
        offscreen::render(&gpu, &renderer, &mut face, &ch, &Shot::default(), &target).unwrap();
    assert!(drawn > 0 && coverage(&rgba) > 0.05);
    assert_eq!(gpu.error_count(), 0);
}

#[test]
fn the_head_is_framed_as_a_portrait() {
    let rig = rig();
    let (w, h) = (160u32, 120u32);
    for id in ["guan-yu", "bao-zheng", "cao-cao", "sun-wukong"] {
        let ch = rig.character(id);
        let mut face = rig.face(&ch, "classic");
        let target = Target::new(&rig.gpu, &rig.renderer, w, h);
        let (rgba, _) = offscreen::render(
            &rig.gpu,
            &rig.renderer,
            &mut face,
            &ch,
            &Shot::default(),
            &target,
        )
        .unwrap();
        keep_picture(&format!("portrait-{id}"), w, h, &rgba);
        let crown = (0..h)
            .find(|&y| (0..w).any(|x| is_face(&rgba[4 * (y * w + x) as usize..][..4])))
            .unwrap();
        // The crown sits a tenth or so below the top, and the face fills
        // the picture's middle (it covered 8% when the whole bounding
        // sphere was framed).
        assert!(
            (h / 30..h / 4).contains(&crown),
            "{id}: crown at row {crown} of {h}"
        );
        let cover = coverage(&rgba);
        assert!(cover > 0.3, "{id}: the face covers {:.0}%", cover * 100.0);
    }
}
