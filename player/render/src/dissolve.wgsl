// The picture kept from before a switch, over the new frame: one triangle
// covering the target, one texel per pixel, at the given opacity.

struct Params {
    opacity: f32,
    _pad0: f32,
    _pad1: f32,
    _pad2: f32,
}

@group(0) @binding(0) var<storage, read> params: Params;
@group(0) @binding(1) var picture: texture_2d<f32>;

@vertex
fn vs(@builtin(vertex_index) v: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((v << 1u) & 2u), f32(v & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

@fragment
fn fs(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let size = vec2<i32>(textureDimensions(picture));
    let texel = min(vec2<i32>(p.xy), size - vec2<i32>(1));
    let c = textureLoad(picture, texel, 0);
    return vec4<f32>(c.rgb, params.opacity);
}
