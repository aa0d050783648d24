// sparse_tsdf_integrate: projective TSDF integration of one depth image (KinectFusion §3.3) into
// the blocks block_list listed for it (those its band reaches, which block_request / block_retry /
// block_publish allocate, and the allocated ones in front of the surface), under the rule of
// shaders/include/tsdf_update.glsl (the dense tsdf_integrate's rule, the same voxels updated).
// Each workgroup takes listed blocks gl_WorkGroupID.x, + gl_NumWorkGroups.x, ...; invocation
// (x, y) walks the 8 voxels of its block column in z.
// Bindings: 0 depth_m (float[W*H], metres, 0 = invalid), 1 color (uint[W*H] RGBA8, read only with
//   FLAG_COLOR), 2 visible (uint[]: slots), 3 stats (uint[16]: STAT_VISIBLE listed slots),
//   4 keys (ivec4[capacity]: block coordinates), 5..8 TSDF pool pages, 9..12 colour pool pages
//   (tsdf_voxel.glsl slabs; pool index = slot * 512 + local index, block_map.glsl).
// Push constants: mat4 T_cam_world; vec4 intr (fx, fy, cx, cy); vec4 geom (voxel_m, truncation_m,
//   max_weight, 0); uvec4 image (W, H, 0, 0) (112 bytes).
// Specialisation constants: 0 page count, 2 page shift (tsdf_voxel.glsl TSDF_SLAB_COUNT,
//   SLAB_SHIFT), 1 INTEGRATE_FLAGS (tsdf_update.glsl FLAG_*).
// Local size: 8 x 8 x 1, one workgroup per block at a time.
// Reference: vkfusion.reference.sparse_tsdf.integrate
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 8, local_size_y = 8) in;

#define TSDF_BINDING 5
#define COLOR_BINDING 9
#include "tsdf_voxel.glsl"
#include "camera.glsl"
#include "tsdf_update.glsl"
#include "block_stats.glsl"

const uint BLOCK_VOXELS = 512u;

layout(std430, binding = 0) readonly buffer Depth { float depth_m[]; };
layout(std430, binding = 1) readonly buffer Color { uint color_rgba[]; };
layout(std430, binding = 2) readonly buffer Visible { uint visible[]; };
layout(std430, binding = 3) readonly buffer Stats { uint stats[]; };
layout(std430, binding = 4) readonly buffer Keys { ivec4 block_keys[]; };

layout(push_constant) uniform Push {
    mat4 T_cam_world;
    vec4 intr;
    vec4 geom;
    uvec4 image;
} pc;

float depth_at(ivec2 px) { return depth_m[uint(px.y) * pc.image.x + uint(px.x)]; }

// The voxel update written once per pool page (DEFINE_INTEGRATE_PAGE(P): integrate_voxel_P reads
// and writes page P directly). A block lies in one page, the same for the whole workgroup, so
// main runs the copy of its page only: lavapipe skips a loop no invocation enters, but would run
// every case of load_voxel's page switch for every voxel. With one page the loop bounds are
// constant, a plainer loop for lavapipe.
#define DEFINE_INTEGRATE_PAGE(P)                                                                         \
    void integrate_voxel_##P(uint offset, vec3 p_c) {                                                    \
        float truncation_m = pc.geom.y, max_weight = pc.geom.z;                                          \
        Observation o;                                                                                   \
        if (!observe(p_c, pc.intr, ivec2(pc.image.xy), truncation_m, o)) return;                         \
        uint v = tsdf_slab##P.v[offset];                                                                 \
        uint packed = tsdf_update(v, o, truncation_m, max_weight);                                       \
        if (packed != v) tsdf_slab##P.v[offset] = packed;                                                \
        if ((INTEGRATE_FLAGS & FLAG_COLOR) != 0u && o.band)                                              \
            color_slab##P.v[offset] = color_update(color_slab##P.v[offset],                              \
                                                   color_rgba[uint(o.px.y) * pc.image.x + uint(o.px.x)], \
                                                   o.w_obs, max_weight);                                 \
    }
DEFINE_INTEGRATE_PAGE(0)
DEFINE_INTEGRATE_PAGE(1)
DEFINE_INTEGRATE_PAGE(2)
DEFINE_INTEGRATE_PAGE(3)

void main() {
    float voxel = pc.geom.x;
    vec3 dz = rotate_vector(pc.T_cam_world, vec3(0.0, 0.0, voxel));
    uint count = stats[STAT_VISIBLE];
    uvec2 l = gl_LocalInvocationID.xy;
    const uint step = BRICK_SIZE * BRICK_SIZE;
    for (uint n = gl_WorkGroupID.x; n < count; n += gl_NumWorkGroups.x) {
        uint slot = visible[n];
        ivec3 v0 = block_keys[slot].xyz * int(BRICK_SIZE) + ivec3(l, 0);
        vec3 p0 = transform_point(pc.T_cam_world, (vec3(v0) + 0.5) * voxel);
        uint index = slot * BLOCK_VOXELS + l.x + BRICK_SIZE * l.y;
        uint page = index >> SLAB_SHIFT, offset = index & SLAB_MASK;
#define INTEGRATE_PAGE(P)                                                                             \
        if (uint(P) < TSDF_SLAB_COUNT) {                                                               \
            vec3 p = p0;                                                                              \
            for (uint k = TSDF_SLAB_COUNT == 1u || page == uint(P) ? 0u : BRICK_SIZE; k < BRICK_SIZE; ++k, p += dz) \
                integrate_voxel_##P(offset + k * step, p);                                            \
        }
        INTEGRATE_PAGE(0)
        INTEGRATE_PAGE(1)
        INTEGRATE_PAGE(2)
        INTEGRATE_PAGE(3)
    }
}
