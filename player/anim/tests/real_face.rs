//! The animation maths on a real character from the demo pack.

use glam::Vec3;
use lianpu_anim::clip;
use lianpu_anim::cut::{cone_radians, cut, node_normal, sphere_outside, Camera};
use lianpu_anim::pose::{self, Deformed};
use lianpu_format::features::FeatureTable;
use lianpu_format::pack::Pack;
use lianpu_format::poses::PoseLibrary;
use lianpu_format::track::Track;
use lianpu_format::tree::SplatTree;

fn demo_pack() -> &'static [u8] {
    lianpu_content::build::demo_pack_for_tests()
}

struct Face<'a> {
    tree: SplatTree<'a>,
    features: FeatureTable,
    poses: PoseLibrary,
    first: Vec<u32>,
    parent: Vec<u32>,
}

fn face(pack: &Pack<'static>, id: &str) -> Face<'static> {
    let c = pack
        .manifest
        .characters
        .iter()
        .find(|c| c.id == id)
        .unwrap();
    let tree = SplatTree::parse(pack.file(&c.tree).unwrap()).unwrap();
    let first = tree.first_children();
    let mut parent = vec![0u32; tree.node_count()];
    for i in 0..tree.node_count() {
        for k in 0..tree.node(i).children as u32 {
            parent[(first[i] + k) as usize] = i as u32;
        }
    }
    Face {
        features: FeatureTable::parse(pack.file(&c.features).unwrap()).unwrap(),
        poses: PoseLibrary::parse(pack.file(&c.poses).unwrap()).unwrap(),
        tree,
        first,
        parent,
    }
}

fn pose_index(f: &Face, name: &str) -> u16 {
    f.poses.find(name).unwrap() as u16
}

/// Deformed bounding spheres, and the radii the nodes are drawn at.
fn deformed(f: &Face, weights: &[(u16, f32)]) -> (Vec<(Vec3, f32)>, Vec<f32>) {
    let neutral = pose::frames(&f.features, &pose::points(&f.features, &f.poses, &[]));
    let d = Deformed::new(&f.features, &f.poses, &neutral, weights)
        .with_residuals_from_tree(&f.tree, &f.poses);
    let spheres = pose::spheres(&f.tree, &d, &neutral);
    let drawn = pose::drawn_radii(&f.tree, &d, &spheres);
    (spheres, drawn)
}

/// A node the cut drops as facing away: a leaf by its own normal, an inner
/// node by its normal cone.
fn hidden(f: &Face, spheres: &[(Vec3, f32)], camera: &Camera, n: u32) -> bool {
    let node = f.tree.node(n as usize);
    let (c, r) = spheres[n as usize];
    if node.children == 0 {
        camera.faces_away(c, Vec3::from(node.normal))
    } else {
        camera.cone_faces_away(c, r, node_normal(&f.tree, &node), cone_radians(node.cone))
    }
}

fn front_camera(distance: f32) -> Camera {
    Camera::looking_at(
        Vec3::new(0.0, 1.0, distance),
        Vec3::new(0.0, 1.0, 0.0),
        35.0,
        320,
        240,
        1.0,
        500.0,
    )
}

/// Every leaf's path from the root stops exactly once: at a culled node or
/// at the one drawn node on it.
fn assert_proper(f: &Face, spheres: &[(Vec3, f32)], camera: &Camera, drawn: &[u32]) {
    let planes = camera.planes();
    let mut is_drawn = vec![false; f.tree.node_count()];
    for &n in drawn {
        assert!(!is_drawn[n as usize], "node {n} drawn twice");
        is_drawn[n as usize] = true;
    }
    for leaf in 0..f.tree.node_count() {
        if f.tree.node(leaf).children != 0 {
            continue;
        }
        let mut path = vec![leaf as u32];
        while *path.last().unwrap() != 0 {
            path.push(f.parent[*path.last().unwrap() as usize]);
        }
        path.reverse();
        let stop = path.iter().position(|&n| {
            is_drawn[n as usize]
                || sphere_outside(&planes, spheres[n as usize].0, spheres[n as usize].1)
                || hidden(f, spheres, camera, n)
        });
        let stop =
            stop.unwrap_or_else(|| panic!("leaf {leaf}: nothing on its path is drawn or culled"));
        let drawn_on_path = path.iter().filter(|&&n| is_drawn[n as usize]).count();
        assert_eq!(
            drawn_on_path, is_drawn[path[stop] as usize] as usize,
            "leaf {leaf}: {drawn_on_path} drawn nodes on its path"
        );
    }
}

#[test]
fn cut_is_proper_and_refines_with_the_threshold() {
    let pack = Pack::open(demo_pack()).unwrap();
    let f = face(&pack, "guan-yu");
    for weights in [
        vec![],
        vec![(pose_index(&f, "big_aah"), 1.0)],
        vec![
            (pose_index(&f, "smile_open"), 0.7),
            (pose_index(&f, "look_left"), 1.0),
        ],
    ] {
        let (spheres, drawn) = deformed(&f, &weights);
        let camera = front_camera(90.0);
        let mut last = 0;
        for threshold in [16.0, 4.0, 1.0, 0.0] {
            let c = cut(&f.tree, &f.first, &spheres, &drawn, &camera, threshold);
            assert_proper(&f, &spheres, &camera, &c.nodes);
            assert!(
                c.nodes.len() > last,
                "threshold {threshold} px drew {} nodes, coarser drew {last}",
                c.nodes.len()
            );
            last = c.nodes.len();
        }
        let facing = (0..f.tree.node_count())
            .filter(|&i| {
                let n = f.tree.node(i);
                n.children == 0 && !camera.faces_away(spheres[i].0, glam::Vec3::from(n.normal))
            })
            .count();
        // So no normal cone drops a sample that faces the eye.
        assert_eq!(
            last, facing,
            "at 0 px the whole face in view draws every sample that faces the eye"
        );
        assert!(
            facing * 10 < f.tree.header.sample_count as usize * 8,
            "only {facing} of {} samples face away from the front",
            f.tree.header.sample_count
        );
    }
}

#[test]
fn a_close_up_culls_most_of_the_face() {
    let pack = Pack::open(demo_pack()).unwrap();
    let f = face(&pack, "guan-yu");
    let (spheres, drawn) = deformed(&f, &[]);
    // Nose tip at about (0, 0.4, 13); look at it from 8 cm with a narrow lens.
    let camera = Camera::looking_at(
        Vec3::new(0.0, 0.4, 21.0),
        Vec3::new(0.0, 0.4, 13.0),
        20.0,
        320,
        240,
        0.5,
        200.0,
    );
    let c = cut(&f.tree, &f.first, &spheres, &drawn, &camera, 0.0);
    assert_proper(&f, &spheres, &camera, &c.nodes);
    let share = c.nodes.len() as f64 / f.tree.header.sample_count as f64;
    assert!(
        share < 0.3,
        "the close-up still draws {:.0}% of the samples",
        share * 100.0
    );
    assert!(c.culled > 0);
}

#[test]
fn deformed_children_stay_inside_their_parents() {
    let pack = Pack::open(demo_pack()).unwrap();
    let f = face(&pack, "cao-cao");
    let (spheres, _) = deformed(
        &f,
        &[
            (pose_index(&f, "surprise"), 1.0),
            (pose_index(&f, "aah"), 0.5),
        ],
    );
    for i in 1..f.tree.node_count() {
        let (pc, pr) = spheres[f.parent[i] as usize];
        let (cc, cr) = spheres[i];
        assert!(
            pc.distance(cc) + cr <= pr * (1.0 + 1e-4) + 1e-5,
            "node {i} ({:?}) pokes out of its parent ({:?}, radius {pr}) by {}",
            f.tree.node(i).kind,
            f.tree.node(f.parent[i] as usize).kind,
            pc.distance(cc) + cr - pr
        );
    }
}

#[test]
fn independent_poses_combine_exactly() {
    let pack = Pack::open(demo_pack()).unwrap();
    let f = face(&pack, "guan-yu");
    let (l, r) = (pose_index(&f, "blink_left"), pose_index(&f, "blink_right"));
    let neutral = pose::points(&f.features, &f.poses, &[]);
    let left = pose::points(&f.features, &f.poses, &[(l, 1.0)]);
    let right = pose::points(&f.features, &f.poses, &[(r, 1.0)]);
    let both = pose::points(&f.features, &f.poses, &[(l, 1.0), (r, 1.0)]);
    let mut moved_both_ways = 0;
    for i in 0..neutral.len() {
        let expect = neutral[i] + (left[i] - neutral[i]) + (right[i] - neutral[i]);
        assert!(both[i].distance(expect) < 1e-5);
        if left[i].distance(neutral[i]) > 0.05 && right[i].distance(neutral[i]) > 0.05 {
            moved_both_ways += 1;
        }
    }
    // The two blinks move disjoint sets of points (by more than half a mm).
    assert_eq!(moved_both_ways, 0);
    // Half a pose moves each point half as far.
    let half = pose::points(&f.features, &f.poses, &[(l, 0.5)]);
    for i in 0..neutral.len() {
        assert!((half[i] - neutral[i]).distance(0.5 * (left[i] - neutral[i])) < 1e-5);
    }
}

#[test]
fn reference_clip_plays_by_the_clock() {
    let pack = Pack::open(demo_pack()).unwrap();
    let c = pack
        .manifest
        .characters
        .iter()
        .find(|c| c.id == "guan-yu")
        .unwrap();
    let clip = c.clips.iter().find(|k| k.id == "ref-5").unwrap();
    let track = Track::parse(pack.file(&clip.track).unwrap()).unwrap();
    let f = face(&pack, "guan-yu");
    let smile = pose_index(&f, "smile_closed");
    // Half-way through the first action (0.5 s, cosine easing): half a smile.
    let s = clip::sample(&track, 250.0);
    assert_eq!(s.key, Some(0));
    assert_eq!(s.state.weights.len(), 1);
    assert!((s.state.weights[0].1 - 0.5).abs() < 1e-4 && s.state.weights[0].0 == smile);
    assert_eq!(s.caption, Some(("吾乃关羽", "I am Guan Yu")));
    // The last action returns to neutral, reached at the end.
    let end = clip::sample(&track, 2700.0);
    assert_eq!(end.key, None);
    assert!(
        end.state.weights.is_empty() && end.state.rotation == [0.0; 3],
        "{:?}",
        end.state
    );
}

#[test]
fn projected_size_never_grows_from_parent_to_child() {
    let pack = Pack::open(demo_pack()).unwrap();
    let f = face(&pack, "sun-wukong");
    let (spheres, drawn) = deformed(&f, &[(pose_index(&f, "big_aah"), 1.0)]);
    let camera = Camera::looking_at(
        Vec3::new(8.0, 2.0, 30.0),
        Vec3::new(0.0, 0.0, 8.0),
        40.0,
        640,
        480,
        0.5,
        300.0,
    );
    // So a per-node test (the GPU's) selects the same cut as the recursion.
    let threshold = 3.0;
    let c = cut(&f.tree, &f.first, &spheres, &drawn, &camera, threshold);
    let planes = camera.planes();
    let mut per_node = Vec::new();
    for i in 0..f.tree.node_count() {
        let (cc, cr) = spheres[i];
        let px = |n: usize| camera.splat_px(spheres[n].0, spheres[n].1, drawn[n]);
        let parent = f.parent[i] as usize;
        assert!(
            px(i) <= px(parent) * (1.0 + 1e-4) || i == 0,
            "node {i} looks larger than its parent"
        );
        let small = |n: usize| f.tree.node(n).children == 0 || px(n) < threshold;
        let parent_small = i != 0 && px(parent) < threshold;
        // Nothing on the path above is hidden or culled.
        let mut above = Vec::new();
        let mut at = i;
        while at != 0 {
            at = f.parent[at] as usize;
            above.push(at);
        }
        let dropped_above = above.iter().any(|&a| {
            sphere_outside(&planes, spheres[a].0, spheres[a].1)
                || hidden(&f, &spheres, &camera, a as u32)
        });
        if !sphere_outside(&planes, cc, cr)
            && !hidden(&f, &spheres, &camera, i as u32)
            && !dropped_above
            && small(i)
            && !parent_small
        {
            per_node.push(i as u32);
        }
    }
    let mut recursive = c.nodes.clone();
    recursive.sort_unstable();
    assert_eq!(per_node, recursive);
}

#[test]
fn normal_cones_drop_what_faces_away_and_nothing_that_faces_the_eye() {
    let pack = Pack::open(demo_pack()).unwrap();
    let f = face(&pack, "guan-yu");
    let (spheres, drawn) = deformed(&f, &[]);
    let camera = front_camera(90.0);
    // Every leaf below a node faces away: drawing that node is waste.
    let mut all_away = vec![true; f.tree.node_count()];
    for i in (0..f.tree.node_count()).rev() {
        let n = f.tree.node(i);
        all_away[i] = if n.children == 0 {
            camera.faces_away(spheres[i].0, Vec3::from(n.normal))
        } else {
            (f.first[i]..f.first[i] + n.children as u32).all(|c| all_away[c as usize])
        };
    }
    for threshold in [8.0, 3.0] {
        let c = cut(&f.tree, &f.first, &spheres, &drawn, &camera, threshold);
        assert_proper(&f, &spheres, &camera, &c.nodes);
        let wasted = c.nodes.iter().filter(|&&n| all_away[n as usize]).count();
        let dropped = (0..f.tree.node_count() as u32)
            .filter(|&n| f.tree.node(n as usize).children > 0 && hidden(&f, &spheres, &camera, n))
            .count();
        assert!(dropped > 0, "no inner node was dropped by its cone");
        assert!(
            wasted * 25 < c.nodes.len(),
            "{threshold} px: {wasted} of {} drawn nodes face away entirely",
            c.nodes.len()
        );
    }
}

#[test]
fn residuals_made_once_per_pose_equal_those_evaluated_per_frame() {
    let pack = Pack::open(demo_pack()).unwrap();
    let f = face(&pack, "guan-yu");
    let neutral = pose::frames(&f.features, &pose::points(&f.features, &f.poses, &[]));
    let nodes = pose::ResidualNodes::new(&f.tree, &f.features, &f.poses);
    let weights = [
        (pose_index(&f, "smile_open"), 0.6),
        (pose_index(&f, "big_aah"), 0.4),
        (pose_index(&f, "blink_left"), 1.0),
    ];
    let fast =
        Deformed::new(&f.features, &f.poses, &neutral, &weights).with_residuals(&nodes, &f.poses);
    let slow = Deformed::new(&f.features, &f.poses, &neutral, &weights)
        .with_residuals_from_tree(&f.tree, &f.poses);
    assert!(fast.residual_list().len() > 100);
    assert_eq!(fast.residual_list().len(), slow.residual_list().len());
    for (a, b) in fast.residual_list().iter().zip(slow.residual_list()) {
        assert_eq!(a.0, b.0);
        assert!(
            a.1.distance(b.1) <= 1e-6 * (1.0 + b.1.length()),
            "node {}",
            a.0
        );
        assert_eq!(fast.residual_offset(a.0), a.1);
    }
    assert!(fast.residual_list().windows(2).all(|w| w[0].0 < w[1].0));
    // And both as the design says, summed here from the pose library:
    // each pose's correction on the triangle it gives the region alone,
    // times its weight.
    let scales = f.poses.residual_scales();
    let mut want: std::collections::HashMap<u32, Vec3> = Default::default();
    for &(k, w) in &weights {
        let alone = pose::frames(
            &f.features,
            &pose::points(&f.features, &f.poses, &[(k, 1.0)]),
        );
        for r in &f.poses.poses[k as usize].residuals {
            let n = f.tree.node(r.node as usize);
            let local = Vec3::new(n.alpha, n.beta, n.d);
            let frame = &alone[n.region as usize];
            let d = frame.to_model(local + Vec3::from(r.delta(scales))) - frame.to_model(local);
            *want.entry(r.node).or_default() += d * w;
        }
    }
    let both = want
        .keys()
        .filter(|&&n| {
            weights
                .iter()
                .filter(|&&(k, _)| {
                    f.poses.poses[k as usize]
                        .residuals
                        .iter()
                        .any(|r| r.node == n)
                })
                .count()
                > 1
        })
        .count();
    assert!(both > 0, "no sample has residuals in two of the poses");
    assert_eq!(want.len(), fast.residual_list().len());
    for &(n, o) in fast.residual_list() {
        assert!(
            o.distance(want[&n]) <= 1e-5 * (1.0 + o.length()),
            "node {n}: {o} against {}",
            want[&n]
        );
    }
    assert_eq!(fast.residual_reach, slow.residual_reach);
    assert_eq!(fast.residual_offset(u32::MAX), Vec3::ZERO);
}
