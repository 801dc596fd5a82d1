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
    // Where the paint comes from: PAINT_COLOURS, PAINT_TEXTURE or
    // PAINT_SPLIT (face/paint.rs's PaintMode).
    paint: u32,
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

// Textured splats (FORMAT.md sections 9 and 10): each node's place in the
// painting, and the scheme's paint texture (a split face: the subject's
// left half's, then the right's). A splat's pixel samples the painting
// where it lies, so ink lines are as sharp as the texture at any sample
// count; nodes without a frame, and faces without a texture, draw their
// colour column's colour.
struct PaintFrame {
    // u, v as unorm16 (both 0xffff: no frame).
    uv: u32,
    // Gradients of u and v in UV per model unit, six half floats.
    g01: u32,
    g23: u32,
    g45: u32,
}

@group(0) @binding(3) var<storage, read> paint_frames: array<PaintFrame>;
@group(0) @binding(4) var paint_left: texture_2d<f32>;
@group(0) @binding(5) var paint_right: texture_2d<f32>;
@group(0) @binding(6) var paint_sampler: sampler;

const PAINT_COLOURS: u32 = 0u;
const PAINT_TEXTURE: u32 = 1u;
const PAINT_SPLIT: u32 = 2u;
// Below this, a surface seen edge-on: the view ray's walk to the tangent
// plane is capped there (the cut drops leaves past edge-on by asin(0.25)).
const PAINT_MIN_FACING: f32 = 0.25;

// A splat's paint as an affine map of its offset from the centre (model
// units, in the view-facing plane of the splat's quad): UV and the model x
// that picks a split face's half. `on` false: its colour column's colour.
struct PaintMap {
    on: bool,
    uv: vec2<f32>,
    du: vec3<f32>,
    dv: vec3<f32>,
    x: f32,
    normal: vec3<f32>,
}

fn paint_map(s: Splat) -> PaintMap {
    var m: PaintMap;
    m.on = false;
    if (draw_uniforms.paint == PAINT_COLOURS) {
        return m;
    }
    let f = paint_frames[s.node];
    if (f.uv == 0xffffffffu) {
        return m;
    }
    m.on = true;
    m.uv = unpack2x16unorm(f.uv);
    let a = unpack2x16float(f.g01);
    let b = unpack2x16float(f.g23);
    let c = unpack2x16float(f.g45);
    m.du = vec3<f32>(a.x, a.y, b.x);
    m.dv = vec3<f32>(b.y, c.x, c.y);
    m.x = s.sphere.x;
    m.normal = splat_normal(s);
    return m;
}

// The paint coordinates (u, v, model x) at offset `o` from the splat's
// centre in its quad's plane: the point where the view ray through it
// meets the splat's tangent plane.
fn paint_coords(m: PaintMap, o: vec3<f32>) -> vec3<f32> {
    let facing = max(dot(draw_uniforms.toward.xyz, m.normal), PAINT_MIN_FACING);
    let t = o - draw_uniforms.toward.xyz * (dot(o, m.normal) / facing);
    return vec3<f32>(m.uv + vec2<f32>(dot(m.du, t), dot(m.dv, t)), m.x + t.x);
}

// The painting at `c` (u, v, model x) with the UV footprint of a pixel
// (`gx`, `gy`), in linear light; `fallback` where the splat has no frame
// (`on` false).
fn paint_sample(on: bool, c: vec3<f32>, gx: vec2<f32>, gy: vec2<f32>, fallback: vec3<f32>) -> vec3<f32> {
    if (!on) {
        return fallback;
    }
    // Left is the subject's own, towards +x.
    if (draw_uniforms.paint == PAINT_SPLIT && c.z < 0.0) {
        return textureSampleGrad(paint_right, paint_sampler, c.xy, gx, gy).rgb;
    }
    return textureSampleGrad(paint_left, paint_sampler, c.xy, gx, gy).rgb;
}

struct VsOut {
    @builtin(position) position: vec4<f32>,
    // Position in the splat, in units of its radius.
    @location(0) corner: vec2<f32>,
    @location(1) colour: vec3<f32>,
    @location(2) @interpolate(flat) centre: vec4<f32>,
    @location(3) shade: f32,
    // u, v and model x of the painting (paint_coords); u below -1: none.
    @location(4) paint: vec3<f32>,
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
