// tsdf_integrate: projective TSDF integration of one depth image (KinectFusion §3.3) as a
// Curless–Levoy running weighted average, narrow band only. sdf = depth(nearest pixel) - voxel
// camera z (projective z difference); a voxel is updated only when -truncation <= sdf <= +truncation
// (free space beyond the band is not carved, as in voxel-hashing systems); tsdf_obs = sdf /
// truncation. Only the voxels of the bricks listed by tsdf_brick_mark / tsdf_brick_compact are
// visited (the marking is conservative, so the result is that of the rule applied to every voxel).
// Each workgroup takes bricks gl_WorkGroupID.x, + gl_NumWorkGroups.x, ... below the listed count;
// invocation (x, y) walks the 8 voxels of its brick column in z. Writing a voxel with weight > 0
// sets its brick's occupancy flag.
// Bindings: 0 depth_m (float[W*H], metres, 0 = invalid), 1 color (uint[W*H] RGBA8, read only with
//   FLAG_COLOR), 2 list (uint[], linear brick indices), 3 count (uint[1], listed bricks),
//   4..7 TSDF slabs, 8..11 colour slabs (tsdf_voxel.glsl; colour alpha = colour weight in units of
//   1/8), 12 brick occupancy flags (uint[brick count]).
// Push constants: mat4 T_cam_world; vec4 intr (fx, fy, cx, cy); vec4 grid (origin_m xyz,
//   voxel_m); uvec4 res_flags (X, Y, Z, flags); uvec2 image (W, H); float truncation_m;
//   float max_weight (128 bytes). flags: 1 = cos θ / depth weights, 2 = integrate colour.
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

layout(std430, binding = 0) readonly buffer Depth { float depth_m[]; };
layout(std430, binding = 1) readonly buffer Color { uint color_rgba[]; };
layout(std430, binding = 2) readonly buffer List { uint brick_list[]; };
layout(std430, binding = 3) readonly buffer Count { uint brick_count; };

layout(push_constant) uniform Push {
    mat4 T_cam_world;
    vec4 intr;
    vec4 grid;
    uvec4 res_flags;
    uvec2 image;
    float truncation_m;
    float max_weight;
} pc;

const uint FLAG_COS_DEPTH = 1u;
const uint FLAG_COLOR = 2u;
const float COLOR_WEIGHT_SCALE = 8.0;

float depth_at(ivec2 px) { return depth_m[uint(px.y) * pc.image.x + uint(px.x)]; }

// |cos θ| / depth (1 for a fronto-parallel surface at 1 m on the optical axis), normal from
// central differences of back-projected neighbours; 0 at the border or next to invalid depth.
float cos_depth_weight(ivec2 px, float depth) {
    ivec2 wh = ivec2(pc.image);
    if (px.x < 1 || px.y < 1 || px.x >= wh.x - 1 || px.y >= wh.y - 1) return 0.0;
    ivec2 ex = ivec2(1, 0), ey = ivec2(0, 1);
    float l = depth_at(px - ex), r = depth_at(px + ex), u = depth_at(px - ey), d = depth_at(px + ey);
    if (min(min(l, r), min(u, d)) <= 0.0) return 0.0;
    vec3 dx = backproject(pc.intr, vec2(px + ex), r) - backproject(pc.intr, vec2(px - ex), l);
    vec3 dy = backproject(pc.intr, vec2(px + ey), d) - backproject(pc.intr, vec2(px - ey), u);
    vec3 n = cross(dx, dy);
    vec3 ray = backproject(pc.intr, vec2(px), depth);
    float len = length(n) * length(ray);
    return len > 0.0 ? abs(dot(n, ray)) / len / depth : 0.0;
}

void update_color(uint index, uint rgba_obs, float w_obs) {
    vec4 c = unpackUnorm4x8(load_color(index));
    float w = c.a * (255.0 / COLOR_WEIGHT_SCALE);
    vec3 rgb = (w * c.rgb + w_obs * unpackUnorm4x8(rgba_obs).rgb) / (w + w_obs);
    float w_new = min(min(w + w_obs, pc.max_weight), 255.0 / COLOR_WEIGHT_SCALE);
    uvec4 q = uvec4(round(clamp(vec4(rgb, w_new * (COLOR_WEIGHT_SCALE / 255.0)), 0.0, 1.0) * 255.0));
    store_color(index, q.r | (q.g << 8) | (q.b << 16) | (q.a << 24));
}

// true when the voxel was written with weight > 0.
bool integrate_voxel(uint index, vec3 p_c) {
    if (p_c.z <= 0.0) return false;
    ivec2 px = ivec2(floor(project(pc.intr, p_c) + 0.5));
    if (any(lessThan(px, ivec2(0))) || any(greaterThanEqual(px, ivec2(pc.image)))) return false;
    float depth = depth_at(px);
    float sdf = depth - p_c.z;
    if (!(depth > 0.0) || sdf < -pc.truncation_m || sdf > pc.truncation_m) return false;
    float w_obs = (pc.res_flags.w & FLAG_COS_DEPTH) != 0u ? cos_depth_weight(px, depth) : 1.0;
    if (!(w_obs > 0.0)) return false;
    uint v = load_voxel(index);
    float w = voxel_weight(v, pc.max_weight);
    float tsdf = (w * voxel_tsdf(v) + w_obs * (sdf / pc.truncation_m)) / (w + w_obs);
    uint packed = pack_voxel(tsdf, min(w + w_obs, pc.max_weight), pc.max_weight);
    if (packed != v) store_voxel(index, packed);
    if ((pc.res_flags.w & FLAG_COLOR) != 0u)
        update_color(index, color_rgba[uint(px.y) * pc.image.x + uint(px.x)], w_obs);
    return (packed >> 16) != 0u;
}

void main() {
    uvec3 res = pc.res_flags.xyz;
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
