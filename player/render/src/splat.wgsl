// Draws each splat as a camera-facing quad (never a clamped point), round,
// lit from its normal, depth-tested.

struct Uniforms {
    view_proj: mat4x4<f32>,
    right: vec4<f32>,
    up: vec4<f32>,
    light: vec4<f32>,
}

struct Splat {
    sphere: vec4<f32>,
    normal: vec4<f32>,
    node: u32,
    colour: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> draw_u: Uniforms;
@group(0) @binding(1) var<storage, read> draw_splats: array<Splat>;

struct VsOut {
    @builtin(position) position: vec4<f32>,
    @location(0) corner: vec2<f32>,
    @location(1) colour: vec3<f32>,
}

// Colour columns hold sRGB; the target is an sRGB format, which encodes on
// write, so shade in linear light.
fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}

@vertex
fn vs(@builtin(vertex_index) v: u32, @builtin(instance_index) inst: u32) -> VsOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let s = draw_splats[inst];
    let c = corners[v];
    let world = s.sphere.xyz + (c.x * draw_u.right.xyz + c.y * draw_u.up.xyz) * s.sphere.w;
    let rgb = srgb_to_linear(unpack4x8unorm(s.colour).rgb);
    let shade = 0.35 + 0.65 * max(dot(normalize(s.normal.xyz), draw_u.light.xyz), 0.0);
    var out: VsOut;
    out.position = draw_u.view_proj * vec4<f32>(world, 1.0);
    out.corner = c;
    out.colour = rgb * shade;
    return out;
}

@fragment
fn fs(in: VsOut) -> @location(0) vec4<f32> {
    if (dot(in.corner, in.corner) > 1.0) {
        discard;
    }
    return vec4<f32>(in.colour, 1.0);
}
