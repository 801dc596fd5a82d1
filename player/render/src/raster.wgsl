// The 32-bit way: a depth pass, then a colour pass (raster_common.wgsl
// says why two). Also the resolves of both ways, which need no 64-bit type.

// Per pixel: bits of (1 - depth), 0 where nothing was drawn. Positive
// floats order as their bits, so an atomic max keeps the nearest.
@group(1) @binding(0) var<storage, read_write> raster_depth: array<atomic<u32>>;
// Per pixel: the winner's lit linear colour, half floats (`shade`).
@group(1) @binding(1) var<storage, read_write> raster_colour: array<vec2<u32>>;
// The resolve reads them back; the 64-bit path's packed words lie in the
// colour buffer (low word colour, high word depth).
@group(2) @binding(0) var<storage, read> resolve_depth: array<u32>;
@group(2) @binding(1) var<storage, read> resolve_colour: array<vec2<u32>>;

// Lit linear colour as half floats, as the colour buffer holds it (no
// transfer function per splat: on a software rasteriser its powers cost
// more than the pixels).
fn shade(lit: vec3<f32>) -> vec2<u32> {
    let c = clamp(lit, vec3<f32>(0.0), vec3<f32>(1.0));
    return vec2<u32>(pack2x16float(c.rg), pack2x16float(vec2<f32>(c.b, 1.0)));
}

// One pass over this thread's small splat: the depth pass keeps each
// pixel's nearest key, the colour pass writes where its key won.
fn raster_small(gid: vec3<u32>, groups: vec3<u32>, colour_pass: bool) {
    let small = small_splat(gid, groups);
    let s = small.splat;
    let f = small.f;
    if (!f.inside) {
        return;
    }
    let sphere = draw_uniforms.shape == SPHERE;
    var paint = vec3<f32>(0.0);
    var light = 0.0;
    var pp: PixelPaint;
    pp.map.on = false;
    if (colour_pass) {
        paint = splat_paint(s);
        light = lambert(splat_normal(s));
        pp = pixel_paint(s, f);
    }
    let half = highlight_half();
    for (var y = f.lo.y; y <= f.hi.y; y++) {
        for (var x = f.lo.x; x <= f.hi.x; x++) {
            let p = vec2<i32>(x, y);
            if (!covers(f, p)) {
                continue;
            }
            let i = pixel_index(x, y);
            var key = f.key;
            var colour = vec2<u32>(0u);
            var normal = vec3<f32>(0.0);
            if (sphere) {
                let surface = sphere_surface(f, s, p);
                key = surface.key;
                normal = surface.normal;
            }
            if (colour_pass) {
                let here = paint_at_pixel(pp, f, p, paint);
                colour = shade(here * light);
                if (sphere) {
                    colour = shade(sphere_lit(here, normal, half));
                }
            }
            if (!colour_pass) {
                atomicMax(&raster_depth[i], key);
            } else if (atomicLoad(&raster_depth[i]) == key) {
                // Splats at the same depth write the same pixel in either order.
                raster_colour[i] = colour;
            }
        }
    }
}

@compute @workgroup_size(64)
fn raster_depth_pass(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    raster_small(gid, groups, false);
}

@compute @workgroup_size(64)
fn raster_colour_pass(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    raster_small(gid, groups, true);
}

struct Resolved {
    @location(0) colour: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

@fragment
fn fs_resolve(@builtin(position) p: vec4<f32>) -> Resolved {
    let i = u32(p.y) * u32(draw_uniforms.viewport.x) + u32(p.x);
    let key = resolve_depth[i];
    if (key == 0u) {
        discard;
    }
    var out: Resolved;
    let c = resolve_colour[i];
    out.colour = vec4<f32>(unpack2x16float(c.x), unpack2x16float(c.y).x, 1.0);
    out.depth = 1.0 - bitcast<f32>(key);
    return out;
}

// The 64-bit way's resolve: each pixel's word is (depth key, colour).
@fragment
fn fs_resolve_packed(@builtin(position) p: vec4<f32>) -> Resolved {
    let i = u32(p.y) * u32(draw_uniforms.viewport.x) + u32(p.x);
    let word = resolve_colour[i];
    if (word.y == 0u) {
        discard;
    }
    var out: Resolved;
    out.colour = vec4<f32>(unpack_colour(word.x), 1.0);
    out.depth = 1.0 - bitcast<f32>(word.y);
    return out;
}

// The Gaussian's front surface: the small splats' depth (raster_gauss.wgsl)
// into the depth target, before the large splats' depth pass.
@fragment
fn fs_resolve_gauss_depth(@builtin(position) p: vec4<f32>) -> @builtin(frag_depth) f32 {
    let key = resolve_depth[u32(p.y) * u32(draw_uniforms.viewport.x) + u32(p.x)];
    if (key == 0u) {
        discard;
    }
    return 1.0 - bitcast<f32>(key);
}
