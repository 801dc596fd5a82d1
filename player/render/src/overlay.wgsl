// A picture over the frame (captions, the staff screen): a rectangle of
// texels, alpha-blended, one texel per pixel.

struct Overlay {
    // Left, top, right, bottom in clip space.
    rect: vec4<f32>,
    size: vec2<f32>,
    _pad: vec2<f32>,
}

@group(0) @binding(0) var<storage, read> o: Overlay;
@group(0) @binding(1) var picture: texture_2d<f32>;

struct VsOut {
    @builtin(position) position: vec4<f32>,
    @location(0) uv: vec2<f32>,
}

@vertex
fn vs(@builtin(vertex_index) v: u32) -> VsOut {
    let uv = vec2<f32>(f32(v & 1u), f32(v >> 1u));
    var out: VsOut;
    out.position = vec4<f32>(mix(o.rect.x, o.rect.z, uv.x), mix(o.rect.y, o.rect.w, uv.y), 0.0, 1.0);
    out.uv = uv;
    return out;
}

@fragment
fn fs(in: VsOut) -> @location(0) vec4<f32> {
    let texel = vec2<i32>(min(in.uv * o.size, o.size - vec2<f32>(1.0)));
    return textureLoad(picture, texel, 0);
}
