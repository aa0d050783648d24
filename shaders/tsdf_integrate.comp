// tsdf_integrate: projective TSDF integration of one depth image (KinectFusion §3.3) as a
// Curless–Levoy running weighted average. sdf = depth(nearest pixel) - voxel camera z (projective
// z difference); voxels with sdf < -truncation are left alone; tsdf_obs = min(1, sdf / truncation).
// One invocation per (i, j) voxel column; it walks only the k range whose centres can lie inside
// the image frustum and no deeper than max depth + truncation, then tests each voxel exactly.
// Bindings: 0 depth_m (float[W*H], metres, 0 = invalid), 1 color (uint[W*H] RGBA8, read only with
//   FLAG_COLOR), 2 max_depth (uint[1], float bits, from tsdf_depth_range), 3..6 TSDF slabs,
//   7..10 colour slabs (tsdf_voxel.glsl; colour alpha = colour weight in units of 1/8).
// Push constants: mat4 T_cam_world; vec4 intr (fx, fy, cx, cy); vec4 grid (origin_m xyz,
//   voxel_m); uvec4 res_flags (X, Y, Z, flags); uvec2 image (W, H); float truncation_m;
//   float max_weight (128 bytes). flags: 1 = cos θ / depth weights, 2 = integrate colour.
// Local size: 8 x 8 x 1, one invocation per column (i, j).
// Reference: vkfusion.reference.tsdf.integrate
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 8, local_size_y = 8) in;

#define TSDF_BINDING 3
#define COLOR_BINDING 7
#include "tsdf_voxel.glsl"
#include "camera.glsl"

layout(std430, binding = 0) readonly buffer Depth { float depth_m[]; };
layout(std430, binding = 1) readonly buffer Color { uint color_rgba[]; };
layout(std430, binding = 2) readonly buffer MaxDepth { uint max_depth_bits; };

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

// Narrows [lo, hi] to the k with a + b k >= 0.
void clip_range(float a, float b, inout float lo, inout float hi) {
    if (b > 0.0) lo = max(lo, -a / b);
    else if (b < 0.0) hi = min(hi, -a / b);
    else if (a < 0.0) hi = -1.0e30;
}

// Conservative k range of column voxels p0 + k d (camera frame) inside the frustum.
ivec2 column_range(vec3 p0, vec3 d, float z_max) {
    float lo = 0.0;
    float hi = float(pc.res_flags.z - 1u);
    vec4 K = pc.intr;
    vec2 wh = vec2(pc.image);
    clip_range(p0.z, d.z, lo, hi);
    clip_range(z_max - p0.z, -d.z, lo, hi);
    clip_range(K.x * p0.x + (K.z + 0.5) * p0.z, K.x * d.x + (K.z + 0.5) * d.z, lo, hi);
    clip_range((wh.x - 0.5 - K.z) * p0.z - K.x * p0.x, (wh.x - 0.5 - K.z) * d.z - K.x * d.x, lo, hi);
    clip_range(K.y * p0.y + (K.w + 0.5) * p0.z, K.y * d.y + (K.w + 0.5) * d.z, lo, hi);
    clip_range((wh.y - 0.5 - K.w) * p0.z - K.y * p0.y, (wh.y - 0.5 - K.w) * d.z - K.y * d.y, lo, hi);
    if (hi < lo) return ivec2(0, -1);
    int zmax = int(pc.res_flags.z) - 1;
    return ivec2(max(int(floor(lo)) - 1, 0), min(int(ceil(hi)) + 1, zmax));
}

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

void integrate_voxel(uint index, vec3 p_c) {
    if (p_c.z <= 0.0) return;
    ivec2 px = ivec2(floor(project(pc.intr, p_c) + 0.5));
    if (any(lessThan(px, ivec2(0))) || any(greaterThanEqual(px, ivec2(pc.image)))) return;
    float depth = depth_at(px);
    float sdf = depth - p_c.z;
    if (!(depth > 0.0) || sdf < -pc.truncation_m) return;
    float w_obs = (pc.res_flags.w & FLAG_COS_DEPTH) != 0u ? cos_depth_weight(px, depth) : 1.0;
    if (!(w_obs > 0.0)) return;
    uint v = load_voxel(index);
    float w = voxel_weight(v, pc.max_weight);
    float tsdf = (w * voxel_tsdf(v) + w_obs * min(1.0, sdf / pc.truncation_m)) / (w + w_obs);
    uint packed = pack_voxel(tsdf, min(w + w_obs, pc.max_weight), pc.max_weight);
    if (packed != v) store_voxel(index, packed);
    if ((pc.res_flags.w & FLAG_COLOR) != 0u && sdf <= pc.truncation_m)
        update_color(index, color_rgba[uint(px.y) * pc.image.x + uint(px.x)], w_obs);
}

void main() {
    uvec3 res = pc.res_flags.xyz;
    uvec2 ij = gl_GlobalInvocationID.xy;
    if (ij.x >= res.x || ij.y >= res.y || max_depth_bits == 0u) return;
    float voxel = pc.grid.w;
    vec3 p0_w = pc.grid.xyz + (vec3(ij, 0.0) + 0.5) * voxel;
    vec3 p0 = transform_point(pc.T_cam_world, p0_w);
    vec3 d = rotate_vector(pc.T_cam_world, vec3(0.0, 0.0, voxel));
    float z_max = uintBitsToFloat(max_depth_bits) + pc.truncation_m;
    ivec2 k_range = column_range(p0, d, z_max);
    uint column = ij.x + res.x * ij.y;
    uint slice = res.x * res.y;
    for (int k = k_range.x; k <= k_range.y; ++k)
        integrate_voxel(column + slice * uint(k), p0 + float(k) * d);
}
