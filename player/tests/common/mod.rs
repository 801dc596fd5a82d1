//! The demo pack, built once per test binary (at the smallest sample count,
//! for speed), loaded as the player loads packs.

#![allow(dead_code)]

use std::sync::Arc;

use lianpu_player::library::{Character, LoadedPack};
use lianpu_render::{Face, Gpu, Renderer, OFFSCREEN_FORMAT};

pub fn demo_pack_bytes() -> &'static [u8] {
    lianpu_content::build::demo_pack_for_tests()
}

pub fn demo_pack() -> Arc<LoadedPack> {
    Arc::new(LoadedPack::from_bytes(Arc::new(demo_pack_bytes()), "demo pack", None).unwrap())
}

/// Writes `path`.png for a person to look at when LIANPU_TEST_PICTURES names a folder.
pub fn keep_picture(name: &str, width: u32, height: u32, rgba: &[u8]) {
    if let Ok(dir) = std::env::var("LIANPU_TEST_PICTURES") {
        let path = std::path::Path::new(&dir).join(format!("{name}.png"));
        lianpu_player::offscreen::write_png(&path, width, height, rgba).unwrap();
    }
}

pub struct Rig {
    pub gpu: Gpu,
    pub renderer: Renderer,
    pub pack: Arc<LoadedPack>,
}

pub fn rig() -> Rig {
    let gpu = Gpu::new().expect("a GPU adapter (CI installs mesa-vulkan-drivers)");
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    Rig {
        gpu,
        renderer,
        pack: demo_pack(),
    }
}

impl Rig {
    pub fn character(&self, id: &str) -> Character {
        Character::load(&self.pack, id).unwrap()
    }

    pub fn face(&self, ch: &Character, scheme: &str) -> Face {
        let tree = self.pack.tree(&ch.entry).unwrap();
        Face::new(
            &self.gpu,
            &self.renderer,
            &tree,
            &ch.colours(&self.pack, scheme).unwrap(),
        )
    }
}

/// The clear colour as an sRGB target stores it.
pub fn background() -> [u8; 3] {
    let enc = |c: f64| {
        let s = if c <= 0.0031308 {
            12.92 * c
        } else {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    };
    lianpu_render::BACKGROUND.map(enc)
}

/// Anything but the clear colour (dark paint included) is the face.
pub fn is_face(p: &[u8]) -> bool {
    let bg = background();
    (0..3).any(|k| p[k].abs_diff(bg[k]) > 3)
}

pub fn coverage(rgba: &[u8]) -> f64 {
    rgba.chunks_exact(4).filter(|p| is_face(p)).count() as f64 / (rgba.len() / 4) as f64
}
