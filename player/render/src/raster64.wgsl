// The 64-bit way (raster_common.wgsl): one pass, one atomic max of
// (depth key << 32 | colour) per covered pixel. The nearest splat wins
// with its colour in the same operation; at equal depth the larger colour
// does, so the picture does not depend on thread order.

// The colour buffer, holding (depth key << 32 | colour) a pixel here.
@group(1) @binding(1) var<storage, read_write> raster_colour: array<atomic<u64>>;

@compute @workgroup_size(64)
fn raster_packed_pass(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let small = small_splat(gid, groups);
    let s = small.splat;
    let f = small.f;
    if (!f.inside) {
        return;
    }
    let sphere = draw_uniforms.shape == SPHERE;
    let paint = splat_paint(s);
    let light = lambert(splat_normal(s));
    let pp = pixel_paint(s, f);
    let half = highlight_half();
    for (var y = f.lo.y; y <= f.hi.y; y++) {
        for (var x = f.lo.x; x <= f.hi.x; x++) {
            let p = vec2<i32>(x, y);
            if (!covers(f, p)) {
                continue;
            }
            let here = paint_at_pixel(pp, f, p, paint);
            var word = u64(f.key) << 32u | u64(pack_colour(here * light));
            if (sphere) {
                let surface = sphere_surface(f, s, p);
                word = u64(surface.key) << 32u | u64(pack_colour(sphere_lit(here, surface.normal, half)));
            }
            atomicMax(&raster_colour[pixel_index(x, y)], word);
        }
    }
}
