//! The splat renderer. Per frame the CPU computes the feature level (region
//! frames, stretch, the few thousand upper spheres, `lianpu_anim`); one
//! compute pass over every node deforms, culls and selects the level-of-
//! detail cut, appending survivors; one indirect draw renders them in the
//! chosen shape. Nothing is read back inside a frame. The same code draws
//! into a window's surface or into an offscreen texture.

mod dissolve;
mod error;
mod face;
mod formats;
mod gpu;
mod over;
mod overlay;
mod reference;
mod renderer;
mod shape;
mod target;
mod text;
mod timing;
mod upscale;

pub use dissolve::Dissolve;
pub use error::RenderError;
pub use face::{
    splat_for, Drawn, Face, FaceLayouts, FaceMemory, FacePlan, Paint, PaintTexture, PoseTimes,
    Source, Splat,
};
pub use formats::OFFSCREEN_FORMAT;
pub use gpu::{instance_descriptor, Gpu};
pub use overlay::Overlay;
pub use reference::{mesh_vertices, MeshReference, MeshVertex};
pub use renderer::{Cut, Lighting, Renderer, SmallRaster, View, BACKGROUND};
pub use shape::Shape;
pub use target::{Attachments, Target, TargetLayouts};
pub use text::{CpuText, TextBlock, TextLayer};
pub use timing::{PassTime, PassTimer};
pub use upscale::Upscale;

#[cfg(test)]
mod layout_tests {
    //! The Rust structs uploaded to the GPU have the sizes naga gives the
    //! WGSL structs they mirror (the const assertions beside them pin the
    //! same numbers at compile time).
    use wgpu::naga;

    fn struct_sizes(source: &str) -> std::collections::HashMap<String, u32> {
        let module = naga::front::wgsl::parse_str(source).expect("the shader parses");
        let mut layouter = naga::proc::Layouter::default();
        layouter
            .update(module.to_ctx())
            .expect("the layout is computed");
        module
            .types
            .iter()
            .filter_map(|(h, t)| t.name.clone().map(|n| (n, layouter[h].size)))
            .collect()
    }

    #[test]
    fn uploaded_structs_match_their_wgsl() {
        use std::mem::size_of;
        let cut = struct_sizes(include_str!("cut.wgsl"));
        assert_eq!(
            cut["Uniforms"] as usize,
            size_of::<crate::face::records::CutUniforms>()
        );
        assert_eq!(cut["Splat"] as usize, size_of::<crate::face::Splat>());
        assert_eq!(
            cut["Frontier"] as usize,
            size_of::<crate::face::records::FrontierState>()
        );
        assert_eq!(cut["DrawArgs"] as usize, 4 * crate::face::DRAW_ARGS.len());
        let draw = struct_sizes(&crate::renderer::modules::SPLAT.concat());
        assert_eq!(
            draw["Uniforms"] as usize,
            size_of::<crate::face::DrawUniforms>()
        );
        assert_eq!(draw["Splat"] as usize, size_of::<crate::face::Splat>());
        let raster = struct_sizes(&crate::renderer::modules::RASTER.concat());
        assert_eq!(
            raster["DrawArgs"] as usize,
            4 * crate::face::DRAW_ARGS.len()
        );
    }

    /// Each bound variable of `source`: name to (group, binding).
    fn bindings(source: &str) -> std::collections::HashMap<String, (u32, u32)> {
        let module = naga::front::wgsl::parse_str(source).expect("the shader parses");
        module
            .global_variables
            .iter()
            .filter_map(|(_, g)| Some((g.name.clone()?, g.binding.as_ref()?)))
            .map(|(name, b)| (name, (b.group, b.binding)))
            .collect()
    }

    #[test]
    fn named_bindings_are_where_the_shaders_bind_them() {
        use crate::face::binding_names::{IN_CUT, IN_DRAW};
        let cut = bindings(include_str!("cut.wgsl"));
        for (group, binding, name) in IN_CUT {
            assert_eq!(cut.get(name), Some(&(group, binding)), "cut.wgsl {name}");
        }
        assert_eq!(cut.len(), IN_CUT.len(), "cut.wgsl binds {cut:?}");
        use crate::renderer::modules;
        use crate::target::binding::*;
        for (module, parts, own) in [
            ("splat", &modules::SPLAT[..], &IN_SPLAT[..]),
            ("raster", &modules::RASTER, &IN_RASTER),
            ("raster64", &modules::RASTER64, &IN_RASTER64),
            ("raster_gauss", &modules::RASTER_GAUSS, &IN_RASTER_GAUSS),
        ] {
            let found = bindings(&parts.concat());
            // The raster draw does not read the cut's counts.
            let face: Vec<_> = IN_DRAW
                .iter()
                .filter(|b| module != "splat" || b.2 != "draw_args")
                .collect();
            for &(group, binding, name) in face.iter().copied().chain(own) {
                assert_eq!(found.get(name), Some(&(group, binding)), "{module}: {name}");
            }
            assert_eq!(
                found.len(),
                face.len() + own.len(),
                "{module} binds {found:?}"
            );
        }
    }
}
