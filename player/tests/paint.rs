//! Textured splats against the mesh reference: the rig's own triangles
//! drawn with the same camera, lights and paint texture. SSIM (8x8
//! windows, `image-compare`) of the luma over the face's box measures how
//! close each paint comes; a split face picks its texture per pixel.

use std::sync::OnceLock;

use image::{GenericImageView, RgbImage};
use lianpu_content::reference::ReferenceMesh;
use lianpu_player::library::Character;
use lianpu_player::offscreen::{self, Shot};
use lianpu_player::show::loader::{OnGpu, Prepared, WHOLE};
use lianpu_render::{mesh_vertices, Lighting, MeshReference, Paint, PaintTexture, Target};

use crate::common::{self, *};

const SIZE: u32 = 320;
const SAMPLES: usize = 20_000;

/// Guan Yu (content/sources/bench.toml) at the tests' sample count, with
/// his rig's reference mesh.
fn built() -> &'static (Vec<u8>, ReferenceMesh) {
    static BUILT: OnceLock<(Vec<u8>, ReferenceMesh)> = OnceLock::new();
    BUILT.get_or_init(|| {
        let sources =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../content/sources/bench.toml");
        let opts = lianpu_content::character::Options {
            samples: Some(SAMPLES),
            reference_mesh: true,
            ..Default::default()
        };
        let built = lianpu_content::build::build(
            &sources,
            &opts,
            None,
            &lianpu_content::Progress::hidden(),
        )
        .unwrap();
        let reference = built
            .internals
            .into_iter()
            .next()
            .unwrap()
            .reference
            .expect("the build was asked for the mesh reference");
        (built.bytes, reference)
    })
}

struct Pictures {
    rig: Rig,
    on: OnGpu,
    reference: MeshReference,
}

impl Pictures {
    fn new(scheme: &str) -> Pictures {
        let pack = common::loaded_pack(built().0.clone(), "the bench pack");
        let gpu = lianpu_render::Gpu::new().unwrap();
        let renderer = lianpu_render::Renderer::new(&gpu, lianpu_render::OFFSCREEN_FORMAT);
        let on = Prepared::new(&pack, "guan-yu", scheme)
            .unwrap()
            .onto_gpu(&gpu, &renderer, &pack, WHOLE)
            .unwrap();
        let reference = MeshReference::new(&gpu, &renderer);
        Pictures {
            rig: Rig {
                gpu,
                renderer,
                pack,
            },
            on,
            reference,
        }
    }

    fn character(&self) -> &Character {
        &self.on.character
    }

    fn splats(&mut self, weights: &[(u16, f32)]) -> Vec<u8> {
        let target = Target::new(&self.rig.gpu, &self.rig.renderer, SIZE, SIZE);
        let shot = Shot {
            weights: weights.to_vec(),
            ..Shot::default()
        };
        let ch = self.on.character.clone();
        offscreen::render(
            &self.rig.gpu,
            &self.rig.renderer,
            &mut self.on.face,
            &ch,
            &shot,
            &target,
        )
        .unwrap()
        .0
    }

    /// The rig's triangles at `pose` (None: neutral) in `scheme`.
    fn mesh(&self, scheme: &str, pose: Option<&str>) -> Vec<u8> {
        let (_, mesh) = built();
        let (positions, normals) = mesh.posed(pose).unwrap();
        let colours = mesh.colours_of(scheme).unwrap();
        let vertices = mesh_vertices(
            &mesh.triangles,
            positions,
            normals,
            &mesh.uvs,
            colours,
            &mesh.painted,
        );
        let entry = self
            .character()
            .entry
            .schemes
            .iter()
            .find(|s| s.id == scheme)
            .unwrap();
        let file = lianpu_format::texture::PaintTexture::parse(
            self.rig.pack.file(entry.paint.as_deref().unwrap()).unwrap(),
        )
        .unwrap();
        let texture = PaintTexture::new(&self.rig.gpu, &file).unwrap();
        let target = Target::new(&self.rig.gpu, &self.rig.renderer, SIZE, SIZE);
        let camera =
            lianpu_player::scene::framing(self.character().head, [0.0; 3], 1.0, SIZE, SIZE);
        self.reference.render(
            &self.rig.gpu,
            &vertices,
            Some(&texture),
            &camera,
            Lighting::default(),
            &target,
        );
        target.read_rgba(&self.rig.gpu).unwrap()
    }
}

fn rgb(rgba: &[u8]) -> RgbImage {
    RgbImage::from_raw(
        SIZE,
        SIZE,
        rgba.chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
    )
    .unwrap()
}

/// SSIM of `other` against `reference` over the reference's face box, as
/// tests/src/bin/lianpu-ssim.rs measures it.
fn ssim(reference: &[u8], other: &[u8]) -> f64 {
    let (r, o) = (rgb(reference), rgb(other));
    let (mut x0, mut y0, mut x1, mut y1) = (SIZE, SIZE, 0, 0);
    for (x, y, p) in r.enumerate_pixels() {
        if is_face(&[p[0], p[1], p[2]]) {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
    }
    assert!(x0 < x1, "the reference shows a face");
    let luma = |p: &RgbImage| {
        image::DynamicImage::ImageRgb8(p.view(x0, y0, x1 - x0 + 1, y1 - y0 + 1).to_image())
            .to_luma8()
    };
    image_compare::gray_similarity_structure(
        &image_compare::Algorithm::MSSIMSimple,
        &luma(&r),
        &luma(&o),
    )
    .unwrap()
    .score
}

#[test]
fn textured_splats_come_closer_to_the_mesh_than_one_colour_a_splat() {
    let mut p = Pictures::new("classic");
    let smile = p.character().poses.find("smile_open").unwrap() as u16;
    for (pose, weights) in [(None, vec![]), (Some("smile_open"), vec![(smile, 1.0)])] {
        let mesh = p.mesh("classic", pose);
        let textured = p.splats(&weights);
        p.on.face.set_paint(&p.rig.gpu, Paint::Colours);
        let colours = p.splats(&weights);
        let paint = p.on.paints.paint_for(&p.on.character, "classic");
        p.on.face.set_paint(&p.rig.gpu, paint);
        let name = pose.unwrap_or("neutral");
        keep_picture(&format!("paint-{name}-mesh"), SIZE, SIZE, &mesh);
        keep_picture(&format!("paint-{name}-textured"), SIZE, SIZE, &textured);
        keep_picture(&format!("paint-{name}-colours"), SIZE, SIZE, &colours);
        let (t, c) = (ssim(&mesh, &textured), ssim(&mesh, &colours));
        println!("{name}: SSIM against the mesh, textured {t:.4}, one colour a splat {c:.4}");
        if std::env::var("LIANPU_PAINT_FIGURES").is_ok() {
            continue;
        }
        assert!(
            t > TEXTURED_FLOOR,
            "{name}: textured splats reach SSIM {t:.4}"
        );
        assert!(
            c < TEXTURED_FLOOR,
            "{name}: one colour a splat reaches SSIM {c:.4}"
        );
    }
}
// At 20,000 samples in a 320 px picture (splats 2 to 4 px across), the
// floor lies between the two: textured 0.685 neutral and 0.629 smiling,
// one colour a splat 0.552 and 0.510 (lavapipe). The rest of the gap to
// 1 is geometry, not paint: the splats stand a radius past the
// silhouette and over the eyelids, and light by their own normals.
const TEXTURED_FLOOR: f64 = 0.6;

#[test]
fn a_split_face_takes_each_half_from_its_scheme_pixel_by_pixel() {
    let picture = |scheme: &str| Pictures::new(scheme).splats(&[]);
    let split = picture("split");
    let p = Pictures::new("split");
    let halves = p
        .character()
        .entry
        .schemes
        .iter()
        .find(|s| s.id == "split")
        .and_then(|s| s.split.clone())
        .unwrap();
    // The subject's left (model x >= 0) is on the viewer's right.
    let (subject_left, subject_right) = (picture(&halves[0]), picture(&halves[1]));
    let head = p.character().head;
    let camera = lianpu_player::scene::framing(head, [0.0; 3], 1.0, SIZE, SIZE);
    let mid = camera.view_proj * glam::Vec4::new(0.0, head.centre.y, head.centre.z, 1.0);
    let mid_px = (mid.x / mid.w * 0.5 + 0.5) * SIZE as f32;
    let mut checked = [0usize; 2];
    let mut unlike = [0usize; 2];
    for y in 0..SIZE as usize {
        for x in 0..SIZE as usize {
            let i = 4 * (y * SIZE as usize + x);
            let centre = x as f32 + 0.5;
            // Near the midline, where a splat may straddle it: a pixel
            // right on it may hold either.
            let off = centre - mid_px;
            if !(0.75..3.0).contains(&off.abs()) {
                continue;
            }
            let side = usize::from(off < 0.0);
            let expected = [&subject_left, &subject_right][side];
            // Only where the two schemes differ can a pixel show which
            // it took.
            let differ = (0..3).any(|k| subject_left[i + k].abs_diff(subject_right[i + k]) > 12);
            if !is_face(&split[i..i + 4]) || !differ {
                continue;
            }
            checked[side] += 1;
            if (0..3).any(|k| split[i + k].abs_diff(expected[i + k]) > 3) {
                unlike[side] += 1;
            }
        }
    }
    keep_picture("paint-split", SIZE, SIZE, &split);
    for side in 0..2 {
        println!(
            "subject's {}: {} of {} pixels unlike",
            side, unlike[side], checked[side]
        );
        assert!(checked[side] > 300, "{checked:?} pixels of face checked");
        assert!(
            unlike[side] * 100 < checked[side],
            "{} of {} pixels on the subject's {} unlike {}",
            unlike[side],
            checked[side],
            ["left", "right"][side],
            halves[side]
        );
    }
}
