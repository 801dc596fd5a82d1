// A face drawn at a lower resolution, brought up to the frame's: Catmull-
// Rom (the cubic through the texels, sharper than bilinear and without a
// B-spline's blur) in nine bilinear taps, as in Jimenez and Pettineo's
// derivation: each axis's middle two weights are one tap between them.

struct Params {
    // The frame's size in pixels, and the source's.
    frame: vec2<f32>,
    source: vec2<f32>,
}

@group(0) @binding(0) var<storage, read> params: Params;
@group(0) @binding(1) var picture: texture_2d<f32>;
@group(0) @binding(2) var linear: sampler;

@vertex
fn vs(@builtin(vertex_index) v: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((v << 1u) & 2u), f32(v & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

fn tap(x: f32, y: f32) -> vec3<f32> {
    return textureSampleLevel(picture, linear, vec2<f32>(x, y), 0.0).rgb;
}

@fragment
fn fs(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let size = params.source;
    let at = p.xy / params.frame * size;
    let centre = floor(at - 0.5) + 0.5;
    let f = at - centre;
    let w0 = f * (-0.5 + f * (1.0 - 0.5 * f));
    let w1 = 1.0 + f * f * (-2.5 + 1.5 * f);
    let w2 = f * (0.5 + f * (2.0 - 1.5 * f));
    let w3 = f * f * (-0.5 + 0.5 * f);
    let w12 = w1 + w2;
    let t0 = (centre - 1.0) / size;
    let t12 = (centre + w2 / w12) / size;
    let t3 = (centre + 2.0) / size;
    var c = tap(t0.x, t0.y) * w0.x * w0.y + tap(t12.x, t0.y) * w12.x * w0.y
        + tap(t3.x, t0.y) * w3.x * w0.y;
    c += tap(t0.x, t12.y) * w0.x * w12.y + tap(t12.x, t12.y) * w12.x * w12.y
        + tap(t3.x, t12.y) * w3.x * w12.y;
    c += tap(t0.x, t3.y) * w0.x * w3.y + tap(t12.x, t3.y) * w12.x * w3.y
        + tap(t3.x, t3.y) * w3.x * w3.y;
    // The cubic overshoots at hard edges; the frame holds 0 to 1.
    return vec4<f32>(clamp(c, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
}
