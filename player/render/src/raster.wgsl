// Small splats rasterised in compute, after Schütz, Kerbl and Wimmer,
// "Rendering point clouds with compute shaders" (2021): a splat a few
// pixels across costs a software rasteriser more in triangle setup than in
// pixels, and tiny primitives are slow on real GPUs too. One thread per
// small splat (the cut puts them at the end of the splat list): the first
// pass keeps each pixel's nearest depth with an atomic max of its inverted
// bits, the second writes the colour of the splat that won the pixel, and a
// fullscreen resolve writes colour and depth into the targets, where the
// large splats' draw is depth-tested against them. No sort, no read-back.

// As cut.wgsl's DrawArgs (read here, written by the cut).
struct Counts {
    vertex_count: u32,
    instance_count: u32,
    first_vertex: u32,
    first_instance: u32,
    // Large splats, from the start of the list.
    splats: u32,
    // Small splats, from the end of the list.
    small: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(2) var<storage, read> raster_counts: Counts;
// Per pixel: bits of (1 - depth), 0 where nothing was drawn. Positive
// floats order as their bits, so an atomic max keeps the nearest.
@group(1) @binding(0) var<storage, read_write> raster_depth: array<atomic<u32>>;
// Per pixel: the winner's lit linear colour, half floats (`shade`).
@group(1) @binding(1) var<storage, read_write> raster_colour: array<vec2<u32>>;
@group(2) @binding(0) var<storage, read> resolve_depth: array<u32>;
@group(2) @binding(1) var<storage, read> resolve_colour: array<vec2<u32>>;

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
}

fn small_count() -> u32 {
    let cap = draw_uniforms.splat_capacity;
    let large = min(raster_counts.splats, cap);
    return min(raster_counts.small, cap - large);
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
    let half_span = f32(MAX_SPAN / 2);
    let r = min(f.radius, half_span);
    f.lo = max(vec2<i32>(floor(f.centre - vec2<f32>(r))), vec2<i32>(0));
    f.hi = min(vec2<i32>(ceil(f.centre + vec2<f32>(r))), vec2<i32>(size) - vec2<i32>(1));
    f.key = bitcast<u32>(1.0 - ndc.z);
    f.inside = f.key != 0u;
    return f;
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
        out.splat = draw_splats[draw_uniforms.splat_capacity - 1u - k];
        out.f = footprint(out.splat);
    }
    return out;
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
    var whole = vec2<u32>(0u);
    if (colour_pass) {
        paint = srgb_to_linear(unpack4x8unorm(s.colour).rgb);
        whole = shade(paint * lambert(splat_normal(s)));
    }
    let half = normalize(draw_uniforms.key.xyz + draw_uniforms.toward.xyz);
    let width = u32(draw_uniforms.viewport.x);
    for (var y = f.lo.y; y <= f.hi.y; y++) {
        for (var x = f.lo.x; x <= f.hi.x; x++) {
            let p = vec2<i32>(x, y);
            if (!covers(f, p)) {
                continue;
            }
            let i = u32(y) * width + u32(x);
            var key = f.key;
            var colour = whole;
            if (sphere) {
                let surface = sphere_surface(f, s, p);
                key = surface.key;
                if (colour_pass) {
                    let highlight = 0.25 * draw_uniforms.key.w * pow(max(dot(surface.normal, half), 0.0), 24.0);
                    colour = shade(paint * lambert(surface.normal) + vec3<f32>(highlight));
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
