// The cut, level by level, in one compute pass: each `visit` dispatch takes
// the frontier (nodes whose parents were too large on screen), deforms
// each node by its region's frame, culls it against the view frustum, and
// either appends it to the splat list (a leaf, or small enough) or puts its
// children on the next frontier; a one-thread `advance` dispatch then turns
// the next frontier's count into the following dispatch's size. This is
// the recursive QSplat traversal, breadth first, so the cut is proper by
// construction and the work follows the nodes visited, not the tree's
// size. Nothing is read back.

struct Uniforms {
    view_proj: mat4x4<f32>,
    view: mat4x4<f32>,
    planes: array<vec4<f32>, 6>,
    focal_px: f32,
    threshold_px: f32,
    d_scale: f32,
    radius_min: f32,
    // Nodes uploaded so far (streaming): the last uploaded level, from
    // `leaf_from`, stands in for leaves until its children arrive.
    node_count: u32,
    splat_capacity: u32,
    leaf_from: u32,
    // Bit 0: no frustum culling; bit 1: no level of detail (the benchmark's
    // draw-everything path).
    flags: u32,
    residual_count: u32,
    // Splats at most this many pixels across go to the small list, drawn
    // by the compute rasteriser (raster.wgsl); 0: none.
    small_px: f32,
    // Words of node records in each `cut_nodes` chunk (whole nodes).
    node_chunk_words: u32,
    // No sample is drawn wider than this many times its region's spacing
    // (`Region.c.w`): what a frame may fill stays bounded whatever the
    // pack holds.
    leaf_reach: f32,
}

// As face.rs's CutFlags.
const FLAG_NO_CULLING: u32 = 1u;
const FLAG_NO_DETAIL: u32 = 2u;

struct Region {
    a: vec4<f32>, // xyz corner A, w stretch
    b: vec4<f32>, // xyz corner B, w residual reach
    c: vec4<f32>, // w: the region's sample spacing at the neutral pose
    n: vec4<f32>,
}

struct Upper {
    sphere: vec4<f32>,
    normal: vec4<f32>,
}

// 32 bytes, so that 4 M splats fit one 128 MiB binding.
struct Splat {
    sphere: vec4<f32>,
    normal: u32, // pack4x8snorm
    colour: u32,
    node: u32,
    _pad: u32,
}

// The cut's counts. The draw is `draw_chunks`'s, which `advance` keeps in
// step with them; the first four words held a non-indexed draw's
// arguments before and are left free, so that the counts keep their
// offsets (face/readback.rs, raster_common.wgsl).
struct DrawArgs {
    _free0: u32,
    _free1: u32,
    _free2: u32,
    _free3: u32,
    // Large splats, from the start of the list.
    splats: atomic<u32>,
    // Small splats, from the end of the list (raster.wgsl draws them).
    small: atomic<u32>,
    // Samples drawn narrower than their spheres, for `leaf_reach`.
    narrowed: atomic<u32>,
    _pad2: u32,
}

@group(0) @binding(0) var<storage, read> cut_uniforms: Uniforms;
// The node records, in up to four chunks where one binding cannot hold
// them (face/mod.rs's NODE_CHUNKS); unused chunks bind the first again.
@group(0) @binding(1) var<storage, read> cut_nodes: array<u32>;
@group(0) @binding(10) var<storage, read> cut_nodes_1: array<u32>;
@group(0) @binding(11) var<storage, read> cut_nodes_2: array<u32>;
@group(0) @binding(12) var<storage, read> cut_nodes_3: array<u32>;

// Node `i`'s three record words, from the chunk that holds it.
fn node_words(i: u32) -> vec3<u32> {
    let per = cut_uniforms.node_chunk_words;
    let w = 3u * i;
    let c = w / per;
    let o = w - c * per;
    switch c {
        case 0u: { return vec3<u32>(cut_nodes[o], cut_nodes[o + 1u], cut_nodes[o + 2u]); }
        case 1u: { return vec3<u32>(cut_nodes_1[o], cut_nodes_1[o + 1u], cut_nodes_1[o + 2u]); }
        case 2u: { return vec3<u32>(cut_nodes_2[o], cut_nodes_2[o + 1u], cut_nodes_2[o + 2u]); }
        default: { return vec3<u32>(cut_nodes_3[o], cut_nodes_3[o + 1u], cut_nodes_3[o + 2u]); }
    }
}
@group(0) @binding(2) var<storage, read> cut_first_child: array<u32>;
@group(0) @binding(3) var<storage, read> cut_regions: array<Region>;
@group(0) @binding(4) var<storage, read> cut_upper: array<Upper>;
@group(0) @binding(5) var<storage, read> cut_colours: array<u32>;
@group(0) @binding(6) var<storage, read_write> splats: array<Splat>;
@group(0) @binding(7) var<storage, read_write> draw_args: DrawArgs;

struct Frontier {
    // Nodes on the frontier being visited, and on the next one.
    count: u32,
    next_count: atomic<u32>,
    capacity: u32,
    _pad: u32,
}

@group(0) @binding(8) var<storage, read_write> cut_frontier: Frontier;
@group(1) @binding(0) var<storage, read> frontier_in: array<u32>;
@group(1) @binding(1) var<storage, read_write> frontier_out: array<u32>;
// This frame's residuals, sorted by node: x is the node (bits), yzw the
// sample's offset in model space (each pose's correction evaluated on the
// triangle it was measured on, summed with the weights, on the CPU).
@group(0) @binding(9) var<storage, read> cut_residuals: array<vec4<f32>>;

fn residual_of(node: u32) -> vec3<f32> {
    var lo = 0u;
    var hi = cut_uniforms.residual_count;
    while (lo < hi) {
        let mid = (lo + hi) / 2u;
        let k = bitcast<u32>(cut_residuals[mid].x);
        if (k == node) {
            return cut_residuals[mid].yzw;
        }
        if (k < node) {
            lo = mid + 1u;
        } else {
            hi = mid;
        }
    }
    return vec3<f32>(0.0);
}

// Only `advance` binds the indirect arguments: a dispatch may not read a
// buffer as arguments while it is bound for writing.
// Then the compute rasteriser's workgroups, from the small splats.
@group(1) @binding(2) var<storage, read_write> visit_groups: array<u32, 6>;

fn oct_decode(q: u32) -> vec3<f32> {
    let x = f32(q & 0xffu) / 255.0 * 2.0 - 1.0;
    let y = f32((q >> 8u) & 0xffu) / 255.0 * 2.0 - 1.0;
    let z = 1.0 - abs(x) - abs(y);
    var v = vec3<f32>(x, y, z);
    if (z < 0.0) {
        let sx = select(-1.0, 1.0, x >= 0.0);
        let sy = select(-1.0, 1.0, y >= 0.0);
        v = vec3<f32>((1.0 - abs(y)) * sx, (1.0 - abs(x)) * sy, z);
    }
    return normalize(v);
}

struct Node {
    sphere: vec4<f32>,
    normal: vec3<f32>,
    children: u32,
    // The radius a splat of this node is drawn at.
    drawn: f32,
    // The normal cone's half-angle, radians (infinite: no bound).
    cone: f32,
    // Drawn narrower than its sphere (`leaf_reach`).
    narrowed: bool,
}

// As lianpu_format::tree::CONE_DEGREES, in radians (a switch: a constant
// array indexed at run time is copied per call on some drivers).
fn cone_radians(k: u32) -> f32 {
    switch k {
        case 1u: { return 0.034906585; }
        case 2u: { return 0.08726646; }
        case 3u: { return 0.17453292; }
        case 4u: { return 0.34906585; }
        case 5u: { return 0.61086524; }
        case 6u: { return 0.9599311; }
        case 7u: { return 1.3962634; }
        default: { return 1e30; }
    }
}
// As lianpu_anim::cut's BACK_FACING_MARGIN, asin(0.25).
const BACK_FACING_MARGIN: f32 = 0.25268026;
const HALF_PI: f32 = 1.5707964;

// As lianpu_anim::pose::MAX_DRAW_STRETCH.
const MAX_DRAW_STRETCH: f32 = 2.0;

fn node_at(i: u32) -> Node {
    let words = node_words(i);
    let w0 = words.x;
    let w1 = words.y;
    let w2 = words.z;
    let kind = (w2 >> 27u) & 3u;
    var out: Node;
    out.children = select((w2 >> 24u) & 7u, 0u, i >= cut_uniforms.leaf_from);
    out.cone = cone_radians(w2 >> 29u);
    if (kind != 2u) {
        let up = cut_upper[w0];
        out.sphere = up.sphere;
        out.normal = up.normal.xyz;
        out.drawn = up.sphere.w;
        return out;
    }
    let r = cut_regions[w2 & 0xffffu];
    let alpha = -1.0 + f32(w0 & 0xffffu) * (3.0 / 65535.0);
    let beta = -1.0 + f32(w0 >> 16u) * (3.0 / 65535.0);
    let d = f32(bitcast<i32>(w1 << 16u) >> 16u) * cut_uniforms.d_scale;
    var centre = alpha * r.a.xyz + beta * r.b.xyz + (1.0 - alpha - beta) * r.c.xyz + d * r.n.xyz;
    // Only regions whose samples have residuals this frame look them up
    // (their residual reach is positive).
    if (r.b.w > 0.0 && ((w2 >> 24u) & 7u) == 0u) {
        centre += residual_of(i);
    }
    let neutral_radius = cut_uniforms.radius_min * exp2(f32((w2 >> 16u) & 0xffu) / 16.0);
    var radius = neutral_radius * r.a.w;
    // A sample (not a coarser node standing in while the tree streams)
    // is drawn no wider than its region's spacing allows; its sphere, for
    // culling, stays whole.
    var shown = neutral_radius;
    if (((w2 >> 24u) & 7u) == 0u) {
        shown = min(neutral_radius, cut_uniforms.leaf_reach * r.c.w);
    }
    out.narrowed = shown < neutral_radius;
    out.drawn = shown * min(r.a.w, MAX_DRAW_STRETCH);
    if (out.children > 0u) {
        radius += r.b.w;
    }
    out.sphere = vec4<f32>(centre, radius);
    out.normal = oct_decode(w1 >> 16u);
    return out;
}

fn outside(s: vec4<f32>) -> bool {
    for (var k = 0u; k < 6u; k++) {
        let p = cut_uniforms.planes[k];
        if (dot(p.xyz, s.xyz) + p.w < -s.w) {
            return true;
        }
    }
    return false;
}

// As lianpu_anim::cut::Camera::faces_away (BACK_FACING_COS there).
fn faces_away(n: Node) -> bool {
    let p = (cut_uniforms.view * vec4<f32>(n.sphere.xyz, 1.0)).xyz;
    let m = (cut_uniforms.view * vec4<f32>(n.normal, 0.0)).xyz;
    return dot(m, -p) < -0.25 * length(p);
}

// As lianpu_anim::cut::Camera::cone_faces_away.
fn cone_faces_away(n: Node) -> bool {
    let p = (cut_uniforms.view * vec4<f32>(n.sphere.xyz, 1.0)).xyz;
    let dist = length(p);
    if (dist <= n.sphere.w) {
        return false;
    }
    let total = BACK_FACING_MARGIN + n.cone + asin(n.sphere.w / dist);
    if (total >= HALF_PI) {
        return false;
    }
    let m = (cut_uniforms.view * vec4<f32>(n.normal, 0.0)).xyz;
    return dot(m, -p) < -sin(total) * dist;
}

// As lianpu_anim::cut::Camera::splat_px: the drawn splat's diameter at the
// bounding sphere's nearest depth.
fn splat_px(n: Node) -> f32 {
    let z = -(cut_uniforms.view * vec4<f32>(n.sphere.xyz, 1.0)).z;
    if (z <= n.sphere.w) {
        return 1e30;
    }
    return 2.0 * n.drawn * cut_uniforms.focal_px / (z - n.sphere.w);
}

// Appends are counted per workgroup first, so each workgroup makes one
// global atomic add per list instead of one per node.
var<workgroup> wg_splats: atomic<u32>;
var<workgroup> wg_small: atomic<u32>;
var<workgroup> wg_children: atomic<u32>;
var<workgroup> wg_narrowed: atomic<u32>;
var<workgroup> wg_splat_base: u32;
var<workgroup> wg_small_base: u32;
var<workgroup> wg_child_base: u32;

// The drawn splat's diameter in pixels at its centre's depth, as the
// rasteriser will see it.
fn drawn_px(n: Node) -> f32 {
    let z = -(cut_uniforms.view * vec4<f32>(n.sphere.xyz, 1.0)).z;
    return 2.0 * n.drawn * cut_uniforms.focal_px / max(z, 1e-6);
}

@compute @workgroup_size(64)
fn visit(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    if (lid == 0u) {
        atomicStore(&wg_splats, 0u);
        atomicStore(&wg_small, 0u);
        atomicStore(&wg_children, 0u);
        atomicStore(&wg_narrowed, 0u);
    }
    workgroupBarrier();
    let k = gid.x + gid.y * groups.x * 64u;
    // 0: nothing, 1: draw this node, 2: visit its children.
    var action = 0u;
    var i = 0u;
    var n: Node;
    if (k < cut_frontier.count) {
        i = frontier_in[k];
        n = node_at(i);
        let cull = (cut_uniforms.flags & FLAG_NO_CULLING) == 0u;
        let everything = (cut_uniforms.flags & FLAG_NO_DETAIL) != 0u;
        if (cull && outside(n.sphere)) {
            action = 0u;
        } else if (n.children == 0u) {
            action = select(1u, 0u, cull && faces_away(n));
        } else if (cull && cone_faces_away(n)) {
            action = 0u;
        } else if (!everything && splat_px(n) < cut_uniforms.threshold_px) {
            action = 1u;
        } else {
            action = 2u;
        }
    }
    if (action == 1u && n.narrowed) {
        atomicAdd(&wg_narrowed, 1u);
    }
    // 3: draw this node in compute.
    if (action == 1u && cut_uniforms.small_px > 0.0 && drawn_px(n) <= cut_uniforms.small_px) {
        action = 3u;
    }
    var local = 0u;
    if (action == 1u) {
        local = atomicAdd(&wg_splats, 1u);
    } else if (action == 3u) {
        local = atomicAdd(&wg_small, 1u);
    } else if (action == 2u) {
        local = atomicAdd(&wg_children, n.children);
    }
    workgroupBarrier();
    if (lid == 0u) {
        wg_splat_base = atomicAdd(&draw_args.splats, atomicLoad(&wg_splats));
        wg_small_base = atomicAdd(&draw_args.small, atomicLoad(&wg_small));
        wg_child_base = atomicAdd(&cut_frontier.next_count, atomicLoad(&wg_children));
        let narrowed = atomicLoad(&wg_narrowed);
        if (narrowed > 0u) {
            atomicAdd(&draw_args.narrowed, narrowed);
        }
    }
    workgroupBarrier();
    if (action == 1u || action == 3u) {
        // Small splats fill the list from its end. Past the budget the two
        // ends meet: a slot may be written twice, and the counts `advance`
        // and the readers clamp keep the ranges apart.
        var slot = wg_splat_base + local;
        if (action == 3u) {
            slot = cut_uniforms.splat_capacity - 1u - (wg_small_base + local);
        }
        if (wg_splat_base + local < cut_uniforms.splat_capacity || action == 3u) {
            if (action == 1u || wg_small_base + local < cut_uniforms.splat_capacity) {
                splats[slot] = Splat(vec4<f32>(n.sphere.xyz, n.drawn), pack4x8snorm(vec4<f32>(n.normal, 0.0)), cut_colours[i], i, 0u);
            }
        }
    } else if (action == 2u) {
        let at = wg_child_base + local;
        let first = cut_first_child[i];
        for (var c = 0u; c < n.children; c++) {
            if (at + c < cut_frontier.capacity) {
                frontier_out[at + c] = first + c;
            }
        }
    }
}

// One indexed draw of up to SPLATS_PER_CHUNK quads: four vertices and six
// 16-bit indices a splat, so a vertex shader runs four times a splat where
// a non-indexed list ran it six (software rasterisers run instanced draws
// an instance at a time, so no instancing either).
struct DrawChunk {
    index_count: u32,
    instance_count: u32,
    first_index: u32,
    base_vertex: u32,
    first_instance: u32,
}

const SPLATS_PER_CHUNK: u32 = 16384u;

@group(1) @binding(3) var<storage, read_write> draw_chunks: array<DrawChunk>;

// One thread: the next frontier becomes the one to visit.
@compute @workgroup_size(1)
fn advance() {
    let count = min(atomicLoad(&cut_frontier.next_count), cut_frontier.capacity);
    atomicStore(&cut_frontier.next_count, 0u);
    cut_frontier.count = count;
    let groups = (count + 63u) / 64u;
    visit_groups[0] = min(groups, 65535u);
    visit_groups[1] = (groups + 65534u) / 65535u;
    visit_groups[2] = 1u;
    let large = min(atomicLoad(&draw_args.splats), cut_uniforms.splat_capacity);
    for (var k = 0u; k < arrayLength(&draw_chunks); k++) {
        let first = k * SPLATS_PER_CHUNK;
        let n = min(large - min(large, first), SPLATS_PER_CHUNK);
        draw_chunks[k] = DrawChunk(6u * n, 1u, 0u, 4u * first, 0u);
    }
    let small = min(atomicLoad(&draw_args.small), cut_uniforms.splat_capacity - large);
    let raster = (small + 63u) / 64u;
    visit_groups[3] = min(raster, 65535u);
    visit_groups[4] = (raster + 65534u) / 65535u;
    visit_groups[5] = 1u;
}
