// The Gaussian's small splats in compute, in step with its raster passes
// (splat.wgsl) so that the blend keeps its normalisation across both:
// 1. `gauss_small_depth`: each small splat's disc, pushed back by one
//    radius, keeps each pixel's nearest depth (atomic max of inverted
//    bits), as vs_gauss_depth does for the large ones. The gauss_depth
//    render pass resolves it into the depth target (fs_resolve_gauss_depth)
//    before the large splats' depth, so the front surface is one depth.
// 2. `gauss_small_accum`: each small splat adds weight * colour and weight,
//    in fixed point, to the pixels of its footprint that are not behind
//    that front surface, as fs_gauss does for the large ones into the
//    accumulation target; the normalise pass sums both before it divides.

@group(1) @binding(0) var<storage, read_write> raster_depth: array<atomic<u32>>;
// The colour buffer, holding weight * red, green, blue and weight a
// pixel here, times GAUSS_FIXED.
@group(1) @binding(1) var<storage, read_write> raster_colour: array<atomic<u32>>;
@group(2) @binding(0) var gauss_front: texture_depth_2d;

@compute @workgroup_size(64)
fn gauss_small_depth(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let small = small_splat(gid, groups);
    let s = small.splat;
    let f = small.f;
    if (!f.inside) {
        return;
    }
    let back = draw_uniforms.view_proj * vec4<f32>(s.sphere.xyz - draw_uniforms.toward.xyz * s.sphere.w, 1.0);
    let key = max(bitcast<u32>(1.0 - clamp(back.z / back.w, 0.0, 1.0)), 1u);
    for (var y = f.lo.y; y <= f.hi.y; y++) {
        for (var x = f.lo.x; x <= f.hi.x; x++) {
            if (covers(f, vec2<i32>(x, y))) {
                atomicMax(&raster_depth[pixel_index(x, y)], key);
            }
        }
    }
}

@compute @workgroup_size(64)
fn gauss_small_accum(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let small = small_splat(gid, groups);
    let s = small.splat;
    let f = small.f;
    if (!f.inside) {
        return;
    }
    let depth = 1.0 - bitcast<f32>(f.key);
    let paint = splat_paint(s);
    let light = lambert(splat_normal(s));
    let pp = pixel_paint(s, f);
    let bounds = reach_box(f, GAUSS_REACH);
    for (var y = bounds[0].y; y <= bounds[1].y; y++) {
        for (var x = bounds[0].x; x <= bounds[1].x; x++) {
            let d = (vec2<f32>(f32(x), f32(y)) + vec2<f32>(0.5) - f.centre) / max(f.radius, 1e-6);
            // As fs_gauss: the same weight, cut where it does, and the
            // quad's square reach.
            let w = exp(-GAUSS_K * dot(d, d));
            if (w < 0.02 || max(abs(d.x), abs(d.y)) > GAUSS_REACH) {
                continue;
            }
            if (depth > textureLoad(gauss_front, vec2<i32>(x, y), 0)) {
                continue;
            }
            let i = 4u * (pixel_index(x, y));
            let lit = paint_at_pixel(pp, f, vec2<i32>(x, y), paint) * light;
            let add = vec4<u32>(vec4<f32>(lit * w, w) * GAUSS_FIXED);
            atomicAdd(&raster_colour[i], add.x);
            atomicAdd(&raster_colour[i + 1u], add.y);
            atomicAdd(&raster_colour[i + 2u], add.z);
            atomicAdd(&raster_colour[i + 3u], add.w);
        }
    }
}
