// The mesh reference (reference.rs): the rig's own triangles, deformed by
// the same pose, under the same camera and lights, painted from the same
// texture: the picture the splats approximate. splat_common.wgsl is
// prepended: the uniforms, the lights and the paint's bindings are the
// splat draw's own, so the two can differ only by what they draw.

struct MeshIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    // sRGB colour where it is not painted from the texture; alpha 1:
    // painted.
    @location(3) colour: vec4<f32>,
}

struct MeshOut {
    @builtin(position) position: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) uv: vec2<f32>,
    @location(2) colour: vec4<f32>,
}

@vertex
fn vs_mesh(v: MeshIn) -> MeshOut {
    var out: MeshOut;
    out.position = draw_uniforms.view_proj * vec4<f32>(v.position, 1.0);
    out.normal = v.normal;
    out.uv = v.uv;
    out.colour = v.colour;
    return out;
}

@fragment
fn fs_mesh(in: MeshOut) -> @location(0) vec4<f32> {
    let texture = textureSample(paint_left, paint_sampler, in.uv).rgb;
    var paint = srgb_to_linear(in.colour.rgb);
    if (draw_uniforms.paint != PAINT_COLOURS && in.colour.a > 0.5) {
        paint = texture;
    }
    // Two-sided, as a splat is: a normal facing away is turned to the eye.
    var n = normalize(in.normal + vec3<f32>(0.0, 0.0, 1e-6));
    if (dot(n, draw_uniforms.toward.xyz) < 0.0) {
        n = -n;
    }
    return vec4<f32>(paint * lambert(n), 1.0);
}
