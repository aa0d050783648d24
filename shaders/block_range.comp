// block_range: the camera-z range of the allocated blocks seen through each 8 x 8 pixel tile, for
// sparse_raycast rays without a depth hint (renders): they start at the tile's near z and stop at
// its far z instead of crossing empty space one hash lookup per block. Each block's box, widened by
// one voxel (its samples' lowest corners and their gradient steps), is projected; its pixel
// bounding box's tiles take atomicMin of its near z and atomicMax of its far z (positive floats
// order as their bits; far is kept as the complement of its bits so that one fill of 0xffffffff
// clears both). A box reaching behind near_m covers every tile from near_m.
// Bindings: 0 keys (ivec4[capacity]), 1 stats (uint[16]: STAT_USED allocated slots), 2 range
//   (uvec2[tiles_x * tiles_y]: float bits of near, complement of the float bits of far; the
//   caller fills it with 0xffffffff first: no block).
// Push constants: mat4 T_cam_world; vec4 intr (fx, fy, cx, cy); vec4 geom (voxel_m, near_m, far_m,
//   0); uvec4 image (W, H, tiles_x, tiles_y) (112 bytes).
// Local size: 64; the workgroups loop over the allocated slots with a grid stride.
// Reference: none of its own (no numpy version of the range image): the range must not change
//   what the rays find, so tests/shaders/test_sparse_raycast.py checks shaders/sparse_raycast.comp
//   with it against vkfusion.reference.sparse_tsdf.raycast (full rays).
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

#include "tsdf_voxel.glsl"
#include "camera.glsl"
#include "block_stats.glsl"

layout(std430, binding = 0) readonly buffer Keys { ivec4 block_keys[]; };
layout(std430, binding = 1) readonly buffer Stats { uint stats[]; };
layout(std430, binding = 2) buffer Range { uvec2 range_z[]; };

layout(push_constant) uniform Push {
    mat4 T_cam_world;
    vec4 intr;
    vec4 geom;
    uvec4 image;
} pc;

const uint RANGE_TILE = 8u;

void cover(uvec2 t0, uvec2 t1, float z0, float z1) {
    for (uint ty = t0.y; ty <= t1.y; ++ty)
        for (uint tx = t0.x; tx <= t1.x; ++tx) {
            uint t = ty * pc.image.z + tx;
            atomicMin(range_z[t].x, floatBitsToUint(z0));
            atomicMin(range_z[t].y, ~floatBitsToUint(z1));
        }
}

void main() {
    float voxel = pc.geom.x, near_m = pc.geom.y, far_m = pc.geom.z;
    uvec2 last_tile = pc.image.zw - 1u;
    uint count = stats[STAT_USED];
    uint stride = gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    for (uint slot = gl_GlobalInvocationID.x; slot < count; slot += stride) {
        vec3 lo = (vec3(block_keys[slot].xyz * int(BRICK_SIZE)) - 1.0) * voxel;
        vec3 size = vec3(float(BRICK_SIZE) + 2.0) * voxel;
        vec2 uv_lo = vec2(1.0e30), uv_hi = vec2(-1.0e30);
        float z0 = 1.0e30, z1 = 0.0;
        bool behind = false;
        for (uint c = 0u; c < 8u; ++c) {
            vec3 p = transform_point(pc.T_cam_world, lo + size * vec3(c & 1u, (c >> 1) & 1u, c >> 2));
            z0 = min(z0, p.z);
            z1 = max(z1, p.z);
            if (p.z <= near_m) {
                behind = true;
                continue;
            }
            vec2 uv = project(pc.intr, p);
            uv_lo = min(uv_lo, uv);
            uv_hi = max(uv_hi, uv);
        }
        if (z1 <= near_m || z0 >= far_m) continue;
        z0 = max(z0, near_m);
        z1 = min(z1, far_m);
        if (behind) {
            cover(uvec2(0u), last_tile, z0, z1);
            continue;
        }
        vec2 size_px = vec2(pc.image.xy);
        if (uv_hi.x < -0.5 || uv_hi.y < -0.5 || uv_lo.x > size_px.x - 0.5 || uv_lo.y > size_px.y - 0.5) continue;
        uvec2 t0 = uvec2(clamp(floor(uv_lo + 0.5), vec2(0.0), size_px - 1.0)) / RANGE_TILE;
        uvec2 t1 = uvec2(clamp(floor(uv_hi + 0.5), vec2(0.0), size_px - 1.0)) / RANGE_TILE;
        cover(t0, t1, z0, z1);
    }
}
