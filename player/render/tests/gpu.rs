//! The real pipeline on the machine's GPU (Mesa's software Vulkan driver,
//! lavapipe, in CI): the GPU cut against the CPU reference, and pictures
//! read back.

use glam::Vec3;
use lianpu_anim::cut::{cut, Camera};
use lianpu_anim::frame::Frame;
use lianpu_anim::pose::{self, Deformed};
use lianpu_format::colours::ColourColumn;
use lianpu_format::features::FeatureTable;
use lianpu_format::pack::Pack;
use lianpu_format::poses::PoseLibrary;
use lianpu_format::tree::SplatTree;
use lianpu_render::{Cut, Face, Gpu, Lighting, Renderer, Shape, Target, View, OFFSCREEN_FORMAT};

fn demo_pack() -> &'static [u8] {
    lianpu_content::build::demo_pack_for_tests()
}

struct Character {
    tree: SplatTree<'static>,
    features: FeatureTable,
    poses: PoseLibrary,
    neutral: Vec<Frame>,
    pack: Pack<'static>,
    id: String,
}

fn character(id: &str) -> Character {
    let pack = Pack::open(demo_pack()).unwrap();
    let c = pack
        .manifest
        .characters
        .iter()
        .find(|c| c.id == id)
        .unwrap()
        .clone();
    let tree = SplatTree::parse(pack.file(&c.tree).unwrap()).unwrap();
    let features = FeatureTable::parse(pack.file(&c.features).unwrap()).unwrap();
    let poses = PoseLibrary::parse(pack.file(&c.poses).unwrap()).unwrap();
    let neutral = pose::frames(&features, &pose::points(&features, &poses, &[]));
    Character {
        tree,
        features,
        poses,
        neutral,
        pack,
        id: id.into(),
    }
}

impl Character {
    fn colours(&self, scheme: &str) -> ColourColumn<'static> {
        let c = self
            .pack
            .manifest
            .characters
            .iter()
            .find(|c| c.id == self.id)
            .unwrap();
        let s = c.schemes.iter().find(|s| s.id == scheme).unwrap();
        ColourColumn::parse(
            self.pack.file(&s.file).unwrap(),
            self.tree.header.tree_id,
            self.tree.node_count(),
        )
        .unwrap()
    }

    fn deformed(&self, weights: &[(&str, f32)]) -> Deformed {
        let w: Vec<(u16, f32)> = weights
            .iter()
            .map(|&(n, w)| (self.poses.find(n).unwrap() as u16, w))
            .collect();
        Deformed::new(&self.features, &self.poses, &self.neutral, &w)
            .with_residuals_from_tree(&self.tree, &self.poses)
    }
}

fn gpu() -> Gpu {
    Gpu::new().expect("a GPU adapter (CI installs mesa-vulkan-drivers)")
}

#[test]
fn gpu_cut_equals_cpu_cut() {
    let gpu = gpu();
    eprintln!("adapter: {:?}", gpu.adapter_info.name);
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    let ch = character("guan-yu");
    let geometry = lianpu_format::reach::Geometry::of(&ch.tree, &ch.features).unwrap();
    let spacing = geometry.spacings();
    let plan = lianpu_render::FacePlan::new(&ch.tree).with_spacing(spacing.clone());
    let mut face = Face::with_plan(
        &gpu,
        &renderer,
        &ch.tree,
        plan,
        ch.colours("classic").bytes(),
    )
    .unwrap();
    let target = Target::new(&gpu, &renderer, 160, 120);
    let first = ch.tree.first_children();
    let views = [
        Camera::looking_at(
            Vec3::new(0.0, 1.0, 80.0),
            Vec3::new(0.0, 1.0, 0.0),
            35.0,
            160,
            120,
            1.0,
            500.0,
        ),
        Camera::looking_at(
            Vec3::new(30.0, 5.0, 40.0),
            Vec3::new(0.0, 0.0, 5.0),
            35.0,
            160,
            120,
            1.0,
            500.0,
        ),
        Camera::looking_at(
            Vec3::new(0.0, 0.4, 21.0),
            Vec3::new(0.0, 0.4, 13.0),
            20.0,
            160,
            120,
            0.5,
            200.0,
        ),
    ];
    let poses: [&[(&str, f32)]; 4] = [
        &[],
        &[("big_aah", 1.0)],
        &[("smile_open", 0.6), ("look_left", 1.0)],
        // The blend that threw teeth up the forehead.
        &[("anger", 0.6), ("big_aah", 0.4)],
    ];
    for (v, camera) in views.iter().enumerate() {
        for weights in poses {
            let def = ch.deformed(weights);
            if !weights.is_empty() {
                assert!(
                    !def.residual_list().is_empty(),
                    "{weights:?} moves samples by residuals, so the GPU's are tested"
                );
            }
            face.set_pose(&gpu, &def, &ch.neutral);
            for threshold in [6.0, 1.5] {
                let view = View {
                    camera,
                    leaf_reach: f32::INFINITY,
                    cut: Cut::Lod(threshold),
                    shape: Shape::Round,
                    light: Lighting::default(),
                };
                renderer.render_to(&gpu, &face, &view, &target);
                let mut on_gpu = face.read_cut(&gpu).unwrap();
                on_gpu.sort_unstable();
                let spheres = pose::spheres(&ch.tree, &def, &ch.neutral);
                let drawn = pose::drawn_radii(&ch.tree, &def, &spheres);
                let mut on_cpu = cut(&ch.tree, &first, &spheres, &drawn, camera, threshold).nodes;
                on_cpu.sort_unstable();
                let differ = on_gpu.len().abs_diff(on_cpu.len())
                    + on_gpu
                        .iter()
                        .filter(|n| on_cpu.binary_search(n).is_err())
                        .count();
                assert!(!on_cpu.is_empty());
                assert_eq!(
                    differ,
                    0,
                    "view {v}, pose {weights:?}, {threshold} px: GPU drew {} nodes, CPU {}",
                    on_gpu.len(),
                    on_cpu.len()
                );
                // Where the GPU drew each splat, and how large: the CPU's
                // centre (residuals in model space) and drawn radius, never
                // more than twice the sample's neutral size.
                for sp in face.read_splats(&gpu).unwrap() {
                    let node = ch.tree.node(sp.node as usize);
                    let (centre, bound) = spheres[sp.node as usize];
                    let drawn = def.drawn_radius(&node, bound);
                    let at = Vec3::new(sp.sphere[0], sp.sphere[1], sp.sphere[2]);
                    assert!(
                        at.distance(centre) <= 1e-3 * (1.0 + bound) && (sp.sphere[3] - drawn).abs() <= 1e-4 * (1.0 + drawn),
                        "view {v}, pose {weights:?}: node {} at {at} radius {}, the CPU has {centre} radius {drawn}",
                        sp.node,
                        sp.sphere[3]
                    );
                    if node.kind == lianpu_format::tree::NodeKind::Sub {
                        assert!(
                            sp.sphere[3] <= 2.0 * node.radius * (1.0 + 1e-4),
                            "node {} drawn at {} for a neutral radius of {}",
                            sp.node,
                            sp.sphere[3],
                            node.radius
                        );
                    }
                }
                // The hybrid path draws the same cut, split between the
                // raster draw and the compute rasteriser by size.
                let small_px = 2.0 * threshold;
                let hybrid = View {
                    cut: Cut::Hybrid {
                        threshold_px: threshold,
                        small_px,
                    },
                    ..view
                };
                renderer.render_to(&gpu, &face, &hybrid, &target);
                let mut split = face.read_cut(&gpu).unwrap();
                split.sort_unstable();
                assert_eq!(
                    split, on_cpu,
                    "view {v}, pose {weights:?}: the hybrid cut differs"
                );
                let [large, small] = face.read_counts(&gpu).unwrap();
                assert!(small > 0, "view {v}: nothing was drawn in compute");
                let small_list = &face.read_splats(&gpu).unwrap()[large as usize..];
                for sp in small_list {
                    let centre = glam::Vec3::new(sp.sphere[0], sp.sphere[1], sp.sphere[2]);
                    let z = -camera.view.transform_point3(centre).z;
                    assert!(
                        2.0 * sp.sphere[3] * camera.focal_px / z <= small_px * (1.0 + 1e-4),
                        "node {} in the small list is larger than {small_px} px",
                        sp.node
                    );
                }
                // Narrowed to one spacing: the same cut, each sample drawn
                // at most its region's spacing (as stretched), and the GPU
                // counts the ones it narrowed as the CPU does.
                renderer.render_to(
                    &gpu,
                    &face,
                    &View {
                        leaf_reach: 1.0,
                        ..hybrid
                    },
                    &target,
                );
                let mut narrowed = face.read_cut(&gpu).unwrap();
                narrowed.sort_unstable();
                assert_eq!(narrowed, on_cpu, "view {v}: narrowing changed the cut");
                let mut wide = 0;
                for sp in face.read_splats(&gpu).unwrap() {
                    let node = ch.tree.node(sp.node as usize);
                    let (_, bound) = spheres[sp.node as usize];
                    let mut drawn = def.drawn_radius(&node, bound);
                    if node.children == 0 {
                        let s = spacing[node.region as usize];
                        if node.radius > s {
                            drawn *= s / node.radius;
                            wide += 1;
                        }
                    }
                    assert!(
                        (sp.sphere[3] - drawn).abs() <= 1e-4 * (1.0 + drawn),
                        "view {v}: node {} drawn at radius {}, the CPU has {drawn}",
                        sp.node,
                        sp.sphere[3]
                    );
                }
                assert!(wide > 0, "view {v}: no sample was wider than its spacing");
                let narrowed = face.read_narrowed(&gpu).unwrap() as usize;
                assert!(
                    narrowed.abs_diff(wide) <= 1 + wide / 100,
                    "view {v}, {threshold} px: the GPU narrowed {narrowed} samples, {wide} were wider than their spacing"
                );
            }
        }
    }
}

fn coverage(rgba: &[u8]) -> f64 {
    let lit = rgba
        .chunks_exact(4)
        .filter(|p| p[0] as u32 + p[1] as u32 + p[2] as u32 > 150)
        .count();
    lit as f64 / (rgba.len() / 4) as f64
}

/// The face from the front, 70 cm away, on a `size` square picture.
fn front_camera(size: u32) -> Camera {
    Camera::looking_at(
        Vec3::new(0.0, 1.0, 70.0),
        Vec3::new(0.0, 1.0, 0.0),
        35.0,
        size,
        size,
        1.0,
        500.0,
    )
}

#[test]
fn a_face_appears_and_a_scheme_switch_repaints_it() {
    let gpu = gpu();
    let ch = character("guan-yu");
    let camera = front_camera(200);
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    let target = Target::new(&gpu, &renderer, 200, 200);
    let def = ch.deformed(&[]);
    let mut pictures = Vec::new();
    let mut face = Face::new(&gpu, &renderer, &ch.tree, ch.colours("classic").bytes()).unwrap();
    face.set_pose(&gpu, &def, &ch.neutral);
    for scheme in ["classic", "gold"] {
        // The switch is one upload of the colour column, seen next frame.
        face.set_colours(&gpu, ch.colours(scheme).bytes());
        let view = View {
            camera: &camera,
            leaf_reach: f32::INFINITY,
            cut: Cut::Lod(1.0),
            shape: Shape::Round,
            light: Lighting::default(),
        };
        renderer.render_to(&gpu, &face, &view, &target);
        pictures.push(target.read_rgba(&gpu).unwrap());
    }
    let (red, gold) = (&pictures[0], &pictures[1]);
    if let Ok(dir) = std::env::var("LIANPU_TEST_PICTURES") {
        for (name, rgba) in [("classic", red), ("gold", gold)] {
            let file = std::fs::File::create(format!("{dir}/guan-yu-{name}.png")).unwrap();
            let mut enc = png::Encoder::new(std::io::BufWriter::new(file), 200, 200);
            enc.set_color(png::ColorType::Rgba);
            enc.write_header().unwrap().write_image_data(rgba).unwrap();
        }
    }
    let cov = coverage(red);
    assert!(
        cov > 0.1 && cov < 0.8,
        "the face covers {:.0}% of the picture",
        cov * 100.0
    );
    // Same shape, other paint: where one picture shows red paint, the other
    // shows gold.
    let is_red = |p: &[u8]| p[0] > 80 && p[0] as u32 > 2 * p[1] as u32;
    let is_gold = |p: &[u8]| p[0] > 80 && p[1] as u32 * 10 > p[0] as u32 * 6 && p[2] < p[1];
    let reddish: Vec<usize> = (0..red.len() / 4)
        .filter(|&i| is_red(&red[4 * i..4 * i + 4]))
        .collect();
    assert!(
        reddish.len() > red.len() / 4 / 10,
        "{} red pixels",
        reddish.len()
    );
    let repainted = reddish
        .iter()
        .filter(|&&i| is_gold(&gold[4 * i..4 * i + 4]))
        .count();
    assert!(
        repainted * 10 >= reddish.len() * 8,
        "{repainted} of {} red pixels turned gold",
        reddish.len()
    );
}

#[test]
fn an_overlay_is_drawn_the_right_way_up_where_it_was_put() {
    let gpu = gpu();
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    let target = Target::new(&gpu, &renderer, 64, 48);
    renderer.clear(&gpu, &target.colour_view);
    // A 20x10 picture: its top four rows white, the rest red, opaque.
    let (w, h) = (20u32, 10u32);
    let picture: Vec<u8> = (0..w * h)
        .flat_map(|i| {
            if i / w < 4 {
                [255, 255, 255, 255]
            } else {
                [255, 0, 0, 255]
            }
        })
        .collect();
    let mut overlay = lianpu_render::Overlay::new(&gpu, OFFSCREEN_FORMAT);
    overlay.set(&gpu, Some((&picture, w, h)), (30, 20), (64, 48));
    overlay.draw(&gpu, &target.colour_view);
    let rgba = target.read_rgba(&gpu).unwrap();
    let at = |x: u32, y: u32| &rgba[4 * (y * 64 + x) as usize..][..3];
    assert_eq!(
        at(35, 21),
        [255, 255, 255],
        "the picture's top row is at the top"
    );
    assert_eq!(at(35, 28), [255, 0, 0], "its bottom rows are below");
    assert_eq!(at(29, 21), [0, 0, 0], "nothing left of it");
    assert_eq!(at(35, 30), [0, 0, 0], "nothing below it");
    assert_eq!(at(49, 29), [255, 0, 0], "its bottom right corner");
}

#[test]
fn the_key_light_brightens_the_side_it_comes_from() {
    let gpu = gpu();
    let ch = character("guan-yu");
    let camera = front_camera(160);
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    let target = Target::new(&gpu, &renderer, 160, 160);
    let mut face = Face::new(&gpu, &renderer, &ch.tree, ch.colours("classic").bytes()).unwrap();
    face.set_pose(&gpu, &ch.deformed(&[]), &ch.neutral);
    // Mean brightness of the face's left and right halves (as the viewer
    // sees them), over pixels the face covers.
    let halves = |light: Lighting| {
        let view = View {
            camera: &camera,
            leaf_reach: f32::INFINITY,
            cut: Cut::Lod(1.0),
            shape: Shape::Round,
            light,
        };
        renderer.render_to(&gpu, &face, &view, &target);
        let rgba = target.read_rgba(&gpu).unwrap();
        let mut sums = [(0u64, 0u64); 2];
        for (i, p) in rgba.chunks_exact(4).enumerate() {
            let luma = p[0] as u64 + p[1] as u64 + p[2] as u64;
            if luma > 30 {
                let half = usize::from(i % 160 >= 80);
                sums[half].0 += luma;
                sums[half].1 += 1;
            }
        }
        sums.map(|(s, n)| s as f64 / n.max(1) as f64)
    };
    let from_left = Lighting {
        key_direction: Vec3::new(-1.0, 0.2, 0.6).normalize(),
        key: 1.0,
        fill: 0.0,
        ambient: 0.2,
    };
    let from_right = Lighting {
        key_direction: Vec3::new(1.0, 0.2, 0.6).normalize(),
        ..from_left
    };
    let (l, r) = (halves(from_left), halves(from_right));
    let unlit = halves(Lighting::UNLIT);
    assert!(
        l[0] > l[1] * 1.15,
        "key from the left: left {:.0}, right {:.0}",
        l[0],
        l[1]
    );
    assert!(
        r[1] > r[0] * 1.15,
        "key from the right: left {:.0}, right {:.0}",
        r[0],
        r[1]
    );
    // Unlit, the halves differ only by their paint.
    let paint = unlit[0] / unlit[1];
    assert!((0.8..1.25).contains(&paint), "unlit halves {unlit:?}");
}

/// The bench's per-pass times: each pass the frame encodes is named in
/// order and timed, and the passes fit inside their span. Shapes and paths
/// encode different passes, so a pass left untimed or misnamed shows.
#[test]
fn each_pass_of_a_frame_is_timed_by_name() {
    let gpu = gpu();
    let Some(timer) = lianpu_render::PassTimer::new(&gpu) else {
        panic!("{} has no timestamp queries", gpu.adapter_info.name);
    };
    let ch = character("guan-yu");
    let camera = front_camera(160);
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    let target = Target::new(&gpu, &renderer, 160, 160);
    let mut face = Face::new(&gpu, &renderer, &ch.tree, ch.colours("classic").bytes()).unwrap();
    face.set_pose(&gpu, &ch.deformed(&[]), &ch.neutral);
    let hybrid = Cut::Hybrid {
        threshold_px: 1.0,
        small_px: 3.0,
    };
    let cases: [(Shape, Cut, &[&str]); 4] = [
        (Shape::Round, Cut::Lod(1.0), &["cut", "draw"]),
        (Shape::Round, hybrid, &["cut", "raster", "draw"]),
        (
            Shape::Gaussian,
            Cut::Lod(1.0),
            &["cut", "gauss_depth", "gauss_accum", "normalise"],
        ),
        (
            Shape::Gaussian,
            hybrid,
            &[
                "cut",
                "raster",
                "gauss_depth",
                "gauss_small_accum",
                "gauss_accum",
                "normalise",
            ],
        ),
    ];
    for (shape, cut, want) in cases {
        let view = View {
            camera: &camera,
            leaf_reach: f32::INFINITY,
            cut,
            shape,
            light: Lighting::default(),
        };
        renderer.render_to_timed(&gpu, &face, &view, &target, Some(&timer));
        let (passes, span) = timer.read(&gpu).unwrap();
        let names: Vec<&str> = passes.iter().map(|p| p.pass).collect();
        assert_eq!(names, want, "{shape:?} {cut:?}");
        let sum: f64 = passes.iter().map(|p| p.ms).sum();
        assert!(
            passes.iter().all(|p| p.ms > 0.0) && sum <= span * 1.001 + 1e-3 && span > 0.0,
            "{shape:?} {cut:?}: {passes:?} in a span of {span} ms"
        );
        eprintln!("{shape:?} {cut:?}: {passes:?}, span {span:.2} ms");
    }
    // Read without a frame between: nothing, not the last frame again.
    assert_eq!(timer.read(&gpu).unwrap(), (Vec::new(), 0.0));
}
