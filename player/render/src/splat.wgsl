// Draws the splat list as camera-facing (or, for `quad`, surface-aligned)
// quads: never clamped points, so large splats stay large. Opaque shapes
// are depth-tested and need no sort; the Gaussian is drawn in three passes
// (a depth pass, an additive accumulation of colour and weight near the
// front surface, then a per-pixel division) so that overlaps do not
// brighten and nothing is sorted.

// Uniforms, Splat, the shapes, the bindings and the shading come from
// splat_common.wgsl, prepended.

fn splat_vertex(vertex: u32, scale: f32, push_back: f32) -> VsOut {
    // Four vertices a splat, indexed as two triangles (0 1 2) (2 1 3) in
    // the corner numbering below (face/records.rs's quad_indices).
    let inst = vertex / 4u;
    let v = vertex % 4u;
    var out: VsOut;
    if (inst >= draw_uniforms.splat_capacity) {
        out.position = vec4<f32>(0.0, 0.0, -1.0, 1.0);
        return out;
    }
    // Corners 0 to 3: (-1,-1), (1,-1), (-1,1), (1,1). The triangle shape
    // puts corners 0 to 2 on the equilateral triangle around the unit
    // circle and corner 3 on corner 2, so the second triangle is empty.
    var square = vec2<f32>(f32(v & 1u) * 2.0 - 1.0, f32(v >> 1u) * 2.0 - 1.0);
    var triangle = vec2<f32>(0.0, 2.0); // corners 2 and 3
    if (v == 0u) {
        triangle = vec2<f32>(-1.7320508, -1.0);
    } else if (v == 1u) {
        triangle = vec2<f32>(1.7320508, -1.0);
    }
    let s = splats[inst];
    let normal = splat_normal(s);
    var c = square * scale;
    if (draw_uniforms.shape == TRIANGLE) {
        c = triangle;
    }
    var axis_u = draw_uniforms.right.xyz;
    var axis_v = draw_uniforms.up.xyz;
    if (draw_uniforms.shape == QUAD) {
        // In the surface's tangent plane: a quad seen at a grazing angle
        // narrows, as the surface does.
        let helper = select(vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(1.0, 0.0, 0.0), abs(normal.y) > 0.9);
        axis_u = normalize(cross(helper, normal));
        axis_v = cross(normal, axis_u);
    }
    let r = s.sphere.w;
    let world = s.sphere.xyz + (c.x * axis_u + c.y * axis_v) * r - draw_uniforms.toward.xyz * (push_back * r);
    out.position = draw_uniforms.view_proj * vec4<f32>(world, 1.0);
    out.corner = c;
    out.colour = splat_paint(s);
    out.shade = lambert(normal);
    out.centre = s.sphere;
    out.paint = vec3<f32>(-2.0, 0.0, 0.0);
    let m = paint_map(s);
    if (m.on) {
        out.paint = paint_coords(m, world - s.sphere.xyz);
    }
    return out;
}

// The paint's footprint of a pixel: taken first, in uniform control flow,
// so that the texture is sampled only for the pixels a splat keeps.
fn paint_footprint(in: VsOut) -> mat2x2<f32> {
    return mat2x2<f32>(dpdx(in.paint.xy), dpdy(in.paint.xy));
}

// The fragment's paint, in linear light: the texture where the splat has
// a frame, else its colour.
fn fragment_paint(in: VsOut, g: mat2x2<f32>) -> vec3<f32> {
    return paint_sample(in.paint.x >= -1.0, in.paint, g[0], g[1], in.colour);
}

@vertex
fn vs(@builtin(vertex_index) v: u32) -> VsOut {
    return splat_vertex(v, 1.0, 0.0);
}

@fragment
fn fs(in: VsOut) -> @location(0) vec4<f32> {
    let g = paint_footprint(in);
    if (draw_uniforms.shape == ROUND && dot(in.corner, in.corner) > 1.0) {
        discard;
    }
    if (draw_uniforms.shape == TRIANGLE) {
        // Inside the triangle whose incircle is the unit circle.
        let c = in.corner;
        if (c.y < -1.0 || 0.8660254 * c.x + 0.5 * c.y > 1.0 || -0.8660254 * c.x + 0.5 * c.y > 1.0) {
            discard;
        }
    }
    return vec4<f32>(fragment_paint(in, g) * in.shade, 1.0);
}

struct SphereOut {
    @location(0) colour: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

// A shaded sphere: the quad's pixel finds the sphere's front surface, its
// normal (lit per pixel, with a highlight) and its true depth, so
// neighbouring spheres intersect as solids do.
@fragment
fn fs_sphere(in: VsOut) -> SphereOut {
    let g = paint_footprint(in);
    let d2 = dot(in.corner, in.corner);
    if (d2 > 1.0) {
        discard;
    }
    let paint = fragment_paint(in, g);
    let z = sqrt(1.0 - d2);
    let n = in.corner.x * draw_uniforms.right.xyz + in.corner.y * draw_uniforms.up.xyz + z * draw_uniforms.toward.xyz;
    let world = in.centre.xyz + n * in.centre.w;
    let clip = draw_uniforms.view_proj * vec4<f32>(world, 1.0);
    var out: SphereOut;
    out.colour = vec4<f32>(sphere_lit(paint, n, highlight_half()), 1.0);
    out.depth = clip.z / clip.w;
    return out;
}

// Gaussian pass 1: the front surface's depth, pushed back by one radius so
// that splats on the same surface pass the next pass's test.
@vertex
fn vs_gauss_depth(@builtin(vertex_index) v: u32) -> VsOut {
    return splat_vertex(v, 1.0, 1.0);
}

@fragment
fn fs_gauss_depth(in: VsOut) {
    if (dot(in.corner, in.corner) > 1.0) {
        discard;
    }
}

// Gaussian pass 2: additive (weight * colour, weight).
@vertex
fn vs_gauss(@builtin(vertex_index) v: u32) -> VsOut {
    return splat_vertex(v, GAUSS_REACH, 0.0);
}

@fragment
fn fs_gauss(in: VsOut) -> @location(0) vec4<f32> {
    let g = paint_footprint(in);
    let w = exp(-GAUSS_K * dot(in.corner, in.corner));
    if (w < 0.02) {
        discard;
    }
    return vec4<f32>(fragment_paint(in, g) * in.shade * w, w);
}

// Gaussian pass 3: divide by the summed weight, fading to the background
// where the weight is low (the silhouette).
@group(1) @binding(0) var accum: texture_2d<f32>;

// The small splats' sums (raster_gauss.wgsl) in the colour buffer, in the
// hybrid path.
@group(2) @binding(1) var<storage, read> resolve_colour: array<u32>;

@fragment
fn fs_normalise(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    return normalised(textureLoad(accum, vec2<i32>(p.xy), 0));
}

@fragment
fn fs_normalise_hybrid(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let i = 4u * (u32(p.y) * u32(draw_uniforms.viewport.x) + u32(p.x));
    let small = vec4<f32>(f32(resolve_colour[i]), f32(resolve_colour[i + 1u]), f32(resolve_colour[i + 2u]), f32(resolve_colour[i + 3u])) / GAUSS_FIXED;
    return normalised(textureLoad(accum, vec2<i32>(p.xy), 0) + small);
}

fn normalised(a: vec4<f32>) -> vec4<f32> {
    let bg = draw_uniforms.background.rgb;
    if (a.a <= 1e-5) {
        return vec4<f32>(bg, 1.0);
    }
    let cover = clamp(a.a / 0.5, 0.0, 1.0);
    return vec4<f32>(mix(bg, a.rgb / a.a, cover), 1.0);
}
