// Small splats rasterised in compute, after Schütz, Kerbl and Wimmer,
// "Rendering point clouds with compute shaders" (2021): a splat a few
// pixels across costs a software rasteriser more in triangle setup than in
// pixels, and tiny primitives are slow on real GPUs too. One thread per
// small splat (the cut puts them at the end of the splat list) writes each
// pixel it covers with atomics, keeping the nearest; a fullscreen resolve
// then writes colour and depth into the targets, where the large splats'
// draw is depth-tested against them. No sort, no read-back.
//
// Two ways to keep the nearest, one module each after this shared part:
// raster64.wgsl, where the adapter has 64-bit atomic max, packs depth over
// colour into one word and needs one pass; raster.wgsl keeps the depth
// with a 32-bit atomic max, then writes the colour where a splat's depth
// won, in a second pass.

// As cut.wgsl's DrawArgs (read here, written by the cut).
struct DrawArgs {
    _free0: u32,
    _free1: u32,
    _free2: u32,
    _free3: u32,
    // Large splats, from the start of the list.
    splats: u32,
    // Small splats, from the end of the list.
    small: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(2) var<storage, read> draw_args: DrawArgs;
// The most pixels a small splat's footprint spans on each axis.
const MAX_SPAN: i32 = 9;

struct Footprint {
    inside: bool,
    // Centre and radius in pixels; the pixel box.
    centre: vec2<f32>,
    radius: f32,
    lo: vec2<i32>,
    hi: vec2<i32>,
    key: u32,
    // Model units per pixel at the splat's depth.
    per_px: f32,
}

fn small_count() -> u32 {
    let cap = draw_uniforms.splat_capacity;
    let large = min(draw_args.splats, cap);
    return min(draw_args.small, cap - large);
}

fn footprint(s: Splat) -> Footprint {
    var f: Footprint;
    f.inside = false;
    let clip = draw_uniforms.view_proj * vec4<f32>(s.sphere.xyz, 1.0);
    if (clip.w <= 0.0) {
        return f;
    }
    let ndc = clip.xyz / clip.w;
    if (ndc.z < 0.0 || ndc.z >= 1.0) {
        return f;
    }
    let size = draw_uniforms.viewport.xy;
    f.centre = vec2<f32>((ndc.x * 0.5 + 0.5) * size.x, (0.5 - ndc.y * 0.5) * size.y);
    f.radius = s.sphere.w * draw_uniforms.viewport.z / clip.w;
    f.per_px = clip.w / draw_uniforms.viewport.z;
    let bounds = reach_box(f, 1.0);
    f.lo = bounds[0];
    f.hi = bounds[1];
    f.key = bitcast<u32>(1.0 - ndc.z);
    f.inside = f.key != 0u;
    return f;
}

// The pixel box of a footprint out to `reach` radii (at most MAX_SPAN
// pixels on each axis), within the picture.
fn reach_box(f: Footprint, reach: f32) -> array<vec2<i32>, 2> {
    let size = draw_uniforms.viewport.xy;
    let r = min(f.radius * reach, f32(MAX_SPAN / 2));
    let lo = max(vec2<i32>(floor(f.centre - vec2<f32>(r))), vec2<i32>(0));
    let hi = min(vec2<i32>(ceil(f.centre + vec2<f32>(r))), vec2<i32>(size) - vec2<i32>(1));
    return array<vec2<i32>, 2>(lo, hi);
}

// The pixel whose centre is `p` lies in the splat (as the raster draw's
// fragment test: a disc, or the whole square for the square shape).
fn covers(f: Footprint, p: vec2<i32>) -> bool {
    let d = vec2<f32>(p) + vec2<f32>(0.5) - f.centre;
    if (draw_uniforms.shape == SQUARE) {
        return max(abs(d.x), abs(d.y)) <= f.radius;
    }
    return dot(d, d) <= f.radius * f.radius;
}

// A small splat's paint across its pixels: the painting's coordinates at
// the footprint's centre and their steps per pixel (as the raster draw's
// interpolated paint_coords and their derivatives).
struct PixelPaint {
    map: PaintMap,
    at: vec3<f32>,
    gx: vec3<f32>,
    gy: vec3<f32>,
}

fn pixel_paint(s: Splat, f: Footprint) -> PixelPaint {
    var out: PixelPaint;
    out.map = paint_map(s);
    if (out.map.on) {
        out.at = paint_coords(out.map, vec3<f32>(0.0));
        out.gx = paint_coords(out.map, draw_uniforms.right.xyz * f.per_px) - out.at;
        out.gy = paint_coords(out.map, -draw_uniforms.up.xyz * f.per_px) - out.at;
    }
    return out;
}

// The paint at pixel `p` of footprint `f`, in linear light.
fn paint_at_pixel(pp: PixelPaint, f: Footprint, p: vec2<i32>, fallback: vec3<f32>) -> vec3<f32> {
    let d = vec2<f32>(p) + vec2<f32>(0.5) - f.centre;
    let c = pp.at + pp.gx * d.x + pp.gy * d.y;
    return paint_sample(pp.map.on, c, pp.gx.xy, pp.gy.xy, fallback);
}

// This thread's small splat and its footprint (`inside` false: none).
struct Small {
    splat: Splat,
    f: Footprint,
}

fn small_splat(gid: vec3<u32>, groups: vec3<u32>) -> Small {
    var out: Small;
    out.f.inside = false;
    let k = gid.x + gid.y * groups.x * 64u;
    if (k < small_count()) {
        out.splat = splats[draw_uniforms.splat_capacity - 1u - k];
        out.f = footprint(out.splat);
    }
    return out;
}

// Where pixel (x, y) sits in the per-pixel buffers (row by row).
fn pixel_index(x: i32, y: i32) -> u32 {
    return u32(y) * u32(draw_uniforms.viewport.x) + u32(x);
}

// The sphere shape's surface at pixel `p`, as fs_sphere finds it: its
// normal, and the depth key of that point.
struct Surface {
    normal: vec3<f32>,
    key: u32,
}

fn sphere_surface(f: Footprint, s: Splat, p: vec2<i32>) -> Surface {
    let corner = (vec2<f32>(p) + vec2<f32>(0.5) - f.centre) / max(f.radius, 1e-6) * vec2<f32>(1.0, -1.0);
    let z = sqrt(max(1.0 - dot(corner, corner), 0.0));
    let n = corner.x * draw_uniforms.right.xyz + corner.y * draw_uniforms.up.xyz + z * draw_uniforms.toward.xyz;
    let clip = draw_uniforms.view_proj * vec4<f32>(s.sphere.xyz + n * s.sphere.w, 1.0);
    var out: Surface;
    out.normal = n;
    out.key = max(bitcast<u32>(1.0 - clip.z / clip.w), 1u);
    return out;
}

// A lit linear colour in 30 bits for the 64-bit path: 10 bits a channel
// of its square root (near the eye's response, and one sqrt instead of
// the sRGB curve's powers), under the depth in the same word.
fn pack_colour(lit: vec3<f32>) -> u32 {
    let g = vec3<u32>(round(sqrt(clamp(lit, vec3<f32>(0.0), vec3<f32>(1.0))) * 1023.0));
    return g.r | (g.g << 10u) | (g.b << 20u);
}

fn unpack_colour(c: u32) -> vec3<f32> {
    let g = vec3<f32>(vec3<u32>(c & 0x3ffu, (c >> 10u) & 0x3ffu, (c >> 20u) & 0x3ffu)) / 1023.0;
    return g * g;
}
