// sparse_raycast: surface prediction (KinectFusion §3.4) in the sparse voxel-block map. Marches
// each pixel's ray over camera z in its window: [min_depth, max_depth], narrowed to the pixel's
// tile of the block range image when one is given (block_range.comp: the z range of the
// allocated blocks seen through the tile) and to hint +- hint_window_m with a depth hint (as
// raycast.comp: the pixel's own hint, else the nearest valid one in its 3x3 neighbourhood; no hint
// there, no surface). Where the block holding the sample's lowest trilinear corner voxel is unallocated the
// ray jumps to 0.01 voxel past that (half-voxel shifted) block's exit, one hash lookup per block;
// elsewhere it samples (block_map.glsl neighbours, tsdf_sample.glsl trilinear_observed over the
// observed corners) with the steps of raycast.comp: max(voxel, 0.8 tsdf truncation) while
// positive, one voxel where unknown; first + to - crossing, one secant refinement, a - to +
// crossing ends the ray; normal = normalised central-difference gradient.
// Bindings: 0 vertex (vec4[W*H], world, w = 1 hit / all 0 miss), 1 normal (vec4[W*H], world),
//   2 depth_m (float[W*H], camera z, 0 = miss), 3 voxel (uint[W*H]: pool index of the voxel
//   holding the hit, 0xffffffff = none), 4 table, 5 keys, 6 neighbors (block_map.glsl), 7..10 TSDF
//   pool pages (read only), 11 hint depth (float[W*H] metres, 0 = none), 12 range (uvec2 per
//   RANGE_TILE x RANGE_TILE tile: float bits of near and complement of the float bits of far
//   camera z, block_range.comp; 0xffffffff near = no block).
// Push constants: mat4 T_world_cam; vec4 intr (fx, fy, cx, cy); vec4 geom (voxel_m, truncation_m,
//   min_depth_m, max_depth_m); uvec4 image (W | H << 16, table_mask, flags, tiles_x); float
//   hint_window_m; 3 x pad (128 bytes). flags: 1 = use the hint, 2 = use the range image.
// Specialisation constants: 0 page count, 2 page shift (tsdf_voxel.glsl TSDF_SLAB_COUNT, SLAB_SHIFT).
// Local size: 8 x 8 x 1, one invocation per pixel.
// Reference: vkfusion.reference.sparse_tsdf.raycast
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 8, local_size_y = 8) in;

#define TSDF_BINDING 7
#define TSDF_READONLY
#define BLOCK_TABLE_BINDING 4
#define BLOCK_KEYS_BINDING 5
#define BLOCK_NEIGHBORS_BINDING 6
#include "tsdf_voxel.glsl"
#include "tsdf_sample.glsl"
#include "block_map.glsl"
#include "camera.glsl"
#include "maps.glsl"
#include "raycast_hint.glsl"

layout(std430, binding = 0) writeonly buffer Vertex { vec4 vertex_w[]; };
layout(std430, binding = 1) writeonly buffer Normal { vec4 normal_w[]; };
layout(std430, binding = 2) writeonly buffer Depth { float depth_m[]; };
layout(std430, binding = 3) writeonly buffer VoxelIndex { uint voxel_index[]; };
layout(std430, binding = 11) readonly buffer Hint { float hint_depth_m[]; };
layout(std430, binding = 12) readonly buffer Range { uvec2 range_z[]; };

layout(push_constant) uniform Push {
    mat4 T_world_cam;
    vec4 intr;
    vec4 geom;
    uvec4 image;
    float hint_window_m;
    float pad0;
    float pad1;
    float pad2;
} pc;

const uint FLAG_HINT = 1u;
const uint FLAG_RANGE = 2u;
const uint RANGE_TILE = 8u;
const float BRICK_EXIT_MARGIN = 0.01;  // voxels past the exit of an unallocated block

float hint_at(ivec2 px) { return hint_depth_m[uint(px.y) * (pc.image.x & 0xffffu) + uint(px.x)]; }

const uint UNRESOLVED = 0xfffffffeu;  // a BlockRef slot not looked up yet (resolve() does)

// The block `b` as a BlockRef through `near`'s neighbours when b is beside it, else UNRESOLVED:
// no hash lookup here, so that the sampling loops (which lavapipe runs for every lane, taken
// branches or not) carry none.
BlockRef near_ref(BlockRef near, ivec3 b) {
    ivec3 d = b - near.block;
    if (all(equal(d, ivec3(0)))) return near;
    bool beside = near.slot < UNRESOLVED && all(lessThanEqual(abs(d), ivec3(1)));
    return BlockRef(b, beside ? neighbor_slot(near, d) : UNRESOLVED);
}

// `near_ref`, then the hash when that left the slot unresolved.
BlockRef block_ref(BlockRef near, ivec3 b) {
    BlockRef r = near_ref(near, b);
    if (r.slot == UNRESOLVED) r.slot = find_block(b, pc.image.y);
    return r;
}

// Trilinear TSDF at p_w (tsdf_sample.glsl rule); `anchor` moves to the block of the lowest corner
// voxel (UNRESOLVED when that is not beside it); false where that block is not known allocated or
// no corner is observed.
bool sample_sparse(inout BlockRef anchor, vec3 p_w, out float f) {
    f = 0.0;
    vec3 c = p_w / pc.geom.x - 0.5;
    vec3 c0 = floor(c);
    ivec3 v0 = ivec3(c0);
    anchor = near_ref(anchor, block_of_voxel(v0));
    if (anchor.slot >= UNRESOLVED) return false;
    uint v[8];
    for (uint n = 0u; n < 8u; ++n) v[n] = load_world_voxel(anchor, v0 + ivec3(n & 1u, (n >> 1) & 1u, n >> 2));
    return trilinear_observed(v, c - c0, f);
}

// As sample_sparse, resolving the block through the hash when needed.
bool sample_resolved(inout BlockRef anchor, vec3 p_w, out float f) {
    vec3 c0 = floor(p_w / pc.geom.x - 0.5);
    anchor = block_ref(anchor, block_of_voxel(ivec3(c0)));
    return sample_sparse(anchor, p_w, f);
}

bool gradient_sparse(BlockRef anchor, vec3 p_w, out vec3 grad) {
    grad = vec3(0.0);
    float fp, fm;
    for (int a = 0; a < 3; ++a) {
        vec3 h = vec3(0.0);
        h[a] = pc.geom.x;
        BlockRef ap = anchor, am = anchor;
        if (!sample_resolved(ap, p_w + h, fp) || !sample_resolved(am, p_w - h, fm)) return false;
        grad[a] = fp - fm;
    }
    return true;
}

// One secant step inside the bracket (z0, f0 > 0), (z1, f1 <= 0).
float refine(inout BlockRef anchor, vec3 c, vec3 d, float z0, float f0, float z1, float f1) {
    float z_hit = z0 + (z1 - z0) * f0 / (f0 - f1);
    float f_hit;
    if (!sample_resolved(anchor, c + z_hit * d, f_hit) || f_hit == 0.0) return z_hit;
    if (f_hit > 0.0) return z_hit + (z1 - z_hit) * f_hit / (f_hit - f1);
    return z0 + (z_hit - z0) * f0 / (f0 - f_hit);
}

// Camera z where the ray o + z dv (voxel index coordinates of the lowest corner) leaves the block
// of its point at z, never less than z.
float block_exit(vec3 o, vec3 dv, vec3 inv_dv, vec3 exit_face, float z, out ivec3 b) {
    b = block_of_voxel(ivec3(floor(o + z * dv)));
    vec3 t = (vec3(b * int(BRICK_SIZE)) + exit_face - o) * inv_dv;
    return max(min(min(t.x, t.y), t.z), z);
}

// Camera z of the first + to - crossing along c + z d within window, or 0 (see the header; the
// skip and sample loops are separate so that SIMD lanes skipping blocks do not pay for samples).
float march(inout BlockRef anchor, vec3 c, vec3 d, vec2 window) {
    float voxel = pc.geom.x;
    float per_metre = 1.0 / length(d);
    vec3 dv = d / voxel;
    vec3 o = c / voxel - 0.5;
    vec3 inv_dv = mix(vec3(1.0e30), 1.0 / dv, notEqual(dv, vec3(0.0)));
    vec3 exit_face = mix(vec3(0.0), vec3(BRICK_SIZE), greaterThan(dv, vec3(0.0)));
    float margin = BRICK_EXIT_MARGIN / length(dv);
    float z = window.x, z_prev = 0.0, f_prev = 0.0, f = 0.0;
    bool prev_ok = false, crossed = false;
    while (z <= window.y && !crossed) {
        while (z <= window.y) {
            ivec3 b;
            float z_exit = block_exit(o, dv, inv_dv, exit_face, z, b);
            anchor = block_ref(anchor, b);
            if (anchor.slot != NO_BLOCK) break;
            z = z_exit + margin;
            prev_ok = false;
        }
        while (z <= window.y) {
            bool ok = sample_sparse(anchor, c + z * d, f);
            if (anchor.slot >= UNRESOLVED) break;  // unallocated or not looked up yet: the skip loop
            crossed = ok && prev_ok && f_prev > 0.0 && f <= 0.0;
            if (crossed) break;
            if (ok && prev_ok && f_prev < 0.0 && f > 0.0) return 0.0;
            prev_ok = ok;
            f_prev = f;
            z_prev = z;
            z += (ok && f > 0.0 ? max(voxel, 0.8 * f * pc.geom.y) : voxel) * per_metre;
        }
    }
    return crossed ? refine(anchor, c, d, z_prev, f_prev, z, f) : 0.0;
}

// Camera-z window of the pixel: the depth limits, the tile's block range, the hint.
vec2 pixel_window(uvec2 px, uint width, uint height) {
    vec2 window = pc.geom.zw;
    uint flags = pc.image.z;
    if ((flags & FLAG_RANGE) != 0u) {
        uvec2 r = range_z[(px.y / RANGE_TILE) * pc.image.w + px.x / RANGE_TILE];
        if (r.x == 0xffffffffu) return vec2(1.0, 0.0);
        window = vec2(max(window.x, uintBitsToFloat(r.x)), min(window.y, uintBitsToFloat(~r.y)));
    }
    if ((flags & FLAG_HINT) != 0u) {
        float hint = nearest_hint(px, width, height);
        if (hint == 0.0) return vec2(1.0, 0.0);
        window = vec2(max(window.x, hint - pc.hint_window_m), min(window.y, hint + pc.hint_window_m));
    }
    return window;
}

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.image.x & 0xffffu, height = pc.image.x >> 16;
    if (px.x >= width || px.y >= height) return;
    uint index = px.y * width + px.x;
    vec3 c = pc.T_world_cam[3].xyz;
    vec3 d = rotate_vector(pc.T_world_cam, backproject(pc.intr, vec2(px), 1.0));
    BlockRef anchor = BlockRef(ivec3(0x7fffffff), NO_BLOCK);
    vec2 window = pixel_window(px, width, height);
    float z = window.x <= window.y ? march(anchor, c, d, window) : 0.0;
    vec3 grad;
    if (z > 0.0 && gradient_sparse(anchor, c + z * d, grad) && dot(grad, grad) > 0.0) {
        vec3 p = c + z * d;
        ivec3 v = ivec3(floor(p / pc.geom.x));
        BlockRef hit = block_ref(anchor, block_of_voxel(v));  // NO_BLOCK when unallocated
        vertex_w[index] = vec4(p, 1.0);
        normal_w[index] = vec4(normalize(grad), 1.0);
        depth_m[index] = z;
        voxel_index[index] = hit.slot == NO_BLOCK ? 0xffffffffu : hit.slot * BLOCK_VOXELS + local_index(v);
    } else {
        vertex_w[index] = INVALID_VEC4;
        normal_w[index] = INVALID_VEC4;
        depth_m[index] = 0.0;
        voxel_index[index] = 0xffffffffu;
    }
}
