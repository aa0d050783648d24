// tsdf_integrate: projective TSDF integration of one depth image (KinectFusion §3.3) into a dense
// grid as a Curless–Levoy running weighted average over the bricks listed by tsdf_brick_mark /
// tsdf_brick_compact, under the rule of shaders/include/tsdf_update.glsl (sdf = depth(nearest
// pixel) - voxel camera z; sdf >= -truncation is averaged with min(sdf / truncation, 1), so free
// space in front of the band is carved inside the listed bricks: those the band reaches and the
// occupied ones in front of the surface; colour inside the band only).
// Each workgroup takes bricks gl_WorkGroupID.x, + gl_NumWorkGroups.x, ... below the listed count;
// invocation (x, y) walks the 8 voxels of its brick column in z. Writing a voxel with weight > 0
// sets its brick's occupancy flag.
// Bindings: 0 depth_m (float[W*H], metres, 0 = invalid), 1 color (uint[W*H] RGBA8, read only with
//   FLAG_COLOR), 2 list (uint[], linear brick indices), 3 count (uint[1], listed bricks),
//   4..7 TSDF slabs, 8..11 colour slabs (tsdf_voxel.glsl; colour alpha = colour weight in units of
//   1/8), 12 brick occupancy flags (uint[brick count]).
// Push constants: mat4 T_cam_world; vec4 intr (fx, fy, cx, cy); vec4 grid (origin_m xyz,
//   voxel_m); uvec4 res (X, Y, Z, 0); uvec2 image (W, H); float truncation_m; float max_weight
//   (128 bytes).
// Specialisation constants: 0 slab count (tsdf_voxel.glsl), 1 INTEGRATE_FLAGS (tsdf_update.glsl:
//   1 = cos θ / depth weights, 2 = integrate colour).
// Local size: 8 x 8 x 1, one workgroup per brick at a time.
// Reference: vkfusion.reference.tsdf.integrate
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 8, local_size_y = 8) in;

#define TSDF_BINDING 4
#define COLOR_BINDING 8
#define BRICK_BINDING 12
#include "tsdf_voxel.glsl"
#include "camera.glsl"
#include "tsdf_update.glsl"

layout(std430, binding = 0) readonly buffer Depth { float depth_m[]; };
layout(std430, binding = 1) readonly buffer Color { uint color_rgba[]; };
layout(std430, binding = 2) readonly buffer List { uint brick_list[]; };
layout(std430, binding = 3) readonly buffer Count { uint brick_count; };

layout(push_constant) uniform Push {
    mat4 T_cam_world;
    vec4 intr;
    vec4 grid;
    uvec4 res;
    uvec2 image;
    float truncation_m;
    float max_weight;
} pc;

float depth_at(ivec2 px) { return depth_m[uint(px.y) * pc.image.x + uint(px.x)]; }

// true when the voxel was written with weight > 0.
bool integrate_voxel(uint index, vec3 p_c) {
    Observation o;
    if (!observe(p_c, pc.intr, ivec2(pc.image), pc.truncation_m, o)) return false;
    uint v = load_voxel(index);
    uint packed = tsdf_update(v, o, pc.truncation_m, pc.max_weight);
    if (packed != v) store_voxel(index, packed);
    if ((INTEGRATE_FLAGS & FLAG_COLOR) != 0u && o.band)
        store_color(index, color_update(load_color(index), color_rgba[uint(o.px.y) * pc.image.x + uint(o.px.x)],
                                        o.w_obs, pc.max_weight));
    return (packed >> 16) != 0u;
}

void main() {
    uvec3 res = pc.res.xyz;
    uvec3 bres = brick_res(res);
    float voxel = pc.grid.w;
    vec3 dz = rotate_vector(pc.T_cam_world, vec3(0.0, 0.0, voxel));
    uint slice = res.x * res.y;
    uint count = brick_count;
    for (uint n = gl_WorkGroupID.x; n < count; n += gl_NumWorkGroups.x) {
        uint b = brick_list[n];
        uvec3 brick = uvec3(b % bres.x, (b / bres.x) % bres.y, b / (bres.x * bres.y));
        uvec3 ijk = brick * BRICK_SIZE + uvec3(gl_LocalInvocationID.xy, 0u);
        if (ijk.x >= res.x || ijk.y >= res.y) continue;
        uint k_end = min(ijk.z + BRICK_SIZE, res.z);
        vec3 p = transform_point(pc.T_cam_world, pc.grid.xyz + (vec3(ijk) + 0.5) * voxel);
        uint index = ijk.x + res.x * ijk.y + slice * ijk.z;
        bool written = false;
        for (uint k = ijk.z; k < k_end; ++k, index += slice, p += dz)
            written = integrate_voxel(index, p) || written;
        if (written) brick_flag[b] = 1u;
    }
}
