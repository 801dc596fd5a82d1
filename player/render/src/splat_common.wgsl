// What the splat draw and the compute rasteriser share (prepended to
// splat.wgsl and raster.wgsl): the per-frame parameters, the splat list,
// and the shading.

struct Uniforms {
    view_proj: mat4x4<f32>,
    right: vec4<f32>,
    up: vec4<f32>,
    // Unit vector from the scene towards the eye.
    toward: vec4<f32>,
    // Towards the key and fill lights; their strengths in w.
    key: vec4<f32>,
    fill: vec4<f32>,
    background: vec4<f32>,
    shape: u32,
    splat_capacity: u32,
    ambient: f32,
    _pad1: u32,
    // Width and height in pixels, the camera's focal length in pixels, and
    // the largest splat (pixels across) rasterised in compute.
    viewport: vec4<f32>,
}

struct Splat {
    sphere: vec4<f32>,
    normal: u32,
    colour: u32,
    node: u32,
    _pad: u32,
}

const SQUARE: u32 = 0u;
const ROUND: u32 = 1u;
const QUAD: u32 = 2u;
const TRIANGLE: u32 = 3u;
const GAUSSIAN: u32 = 4u;
const SPHERE: u32 = 5u;

// The Gaussian's footprint reaches past the sample's sphere so neighbours
// blend; the weight at the sphere's edge is exp(-GAUSS_K).
const GAUSS_REACH: f32 = 1.6;
const GAUSS_K: f32 = 1.2;
// Fixed-point scale of the compute rasteriser's Gaussian sums
// (raster_gauss.wgsl): a pixel holds up to 4096 in weight, far more than
// the splats that reach it near the front surface add.
const GAUSS_FIXED: f32 = 1048576.0;

@group(0) @binding(0) var<storage, read> draw_uniforms: Uniforms;
@group(0) @binding(1) var<storage, read> splats: array<Splat>;

struct VsOut {
    @builtin(position) position: vec4<f32>,
    // Position in the splat, in units of its radius.
    @location(0) corner: vec2<f32>,
    @location(1) colour: vec3<f32>,
    @location(2) @interpolate(flat) centre: vec4<f32>,
    @location(3) shade: f32,
}

// Colour columns hold sRGB; targets are sRGB formats that encode on write
// (or linear float for the accumulation), so shade in linear light.
fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}

// Key, fill and ambient on the splat's normal (all six shapes).
fn lambert(n: vec3<f32>) -> f32 {
    return draw_uniforms.ambient
        + draw_uniforms.key.w * max(dot(n, draw_uniforms.key.xyz), 0.0)
        + draw_uniforms.fill.w * max(dot(n, draw_uniforms.fill.xyz), 0.0);
}


// A splat's paint in linear light (its colour column holds sRGB).
fn splat_paint(s: Splat) -> vec3<f32> {
    return srgb_to_linear(unpack4x8unorm(s.colour).rgb);
}

// Halfway between the key light and the eye, for the sphere's highlight.
fn highlight_half() -> vec3<f32> {
    return normalize(draw_uniforms.key.xyz + draw_uniforms.toward.xyz);
}

// The sphere shape lit at its surface normal `n` (the raster draw's and
// the compute rasteriser's alike): key, fill, ambient and a highlight.
fn sphere_lit(paint: vec3<f32>, n: vec3<f32>, half: vec3<f32>) -> vec3<f32> {
    let highlight = 0.25 * draw_uniforms.key.w * pow(max(dot(n, half), 0.0), 24.0);
    return paint * lambert(n) + vec3<f32>(highlight);
}

// A splat's unit normal (nudged off zero, so a zero normal still normalises).
fn splat_normal(s: Splat) -> vec3<f32> {
    return normalize(unpack4x8snorm(s.normal).xyz + vec3<f32>(0.0, 0.0, 1e-4));
}

// One triangle over the whole target (the Gaussian's normalise pass, the
// compute rasteriser's resolve).
@vertex
fn vs_full(@builtin(vertex_index) v: u32) -> @builtin(position) vec4<f32> {
    let xy = vec2<f32>(f32((v << 1u) & 2u), f32(v & 2u)) * 2.0 - 1.0;
    return vec4<f32>(xy, 0.0, 1.0);
}
