// raycast: surface prediction (KinectFusion §3.4). Marches each pixel's ray through the TSDF from
// the grid's entry (or min depth) to its exit (or max depth), stepping max(voxel, 0.8 tsdf
// truncation) while the trilinear TSDF is positive and one voxel where it is unknown, finds the
// first + to - zero crossing (linear interpolation plus one secant refinement; a - to + crossing
// ends the ray), normal = normalised central-difference TSDF gradient.
// Bindings: 0 vertex (vec4[W*H], world, w = 1 hit / all 0 miss), 1 normal (vec4[W*H], world, same
//   rule), 2 depth_m (float[W*H], camera z, 0 = miss), 3..6 TSDF slabs (read only).
// Push constants: mat4 T_world_cam; vec4 intr (fx, fy, cx, cy); vec4 grid (origin_m xyz, voxel_m);
//   uvec4 res_width (X, Y, Z, W); uint height; float truncation_m; float min_depth_m;
//   float max_depth_m (128 bytes).
// Local size: 8 x 8 x 1, one invocation per pixel.
// Reference: vkfusion.reference.raycast.raycast
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 8, local_size_y = 8) in;

#define TSDF_BINDING 3
#define TSDF_READONLY
#include "tsdf_voxel.glsl"
#include "tsdf_sample.glsl"
#include "camera.glsl"
#include "maps.glsl"

layout(std430, binding = 0) writeonly buffer Vertex { vec4 vertex_w[]; };
layout(std430, binding = 1) writeonly buffer Normal { vec4 normal_w[]; };
layout(std430, binding = 2) writeonly buffer Depth { float depth_m[]; };

layout(push_constant) uniform Push {
    mat4 T_world_cam;
    vec4 intr;
    vec4 grid;
    uvec4 res_width;
    uint height;
    float truncation_m;
    float min_depth_m;
    float max_depth_m;
} pc;

// Camera-z interval [near, far] in which the ray c + z d lies inside the box of voxel centres.
vec2 box_interval(Grid g, vec3 c, vec3 d) {
    vec3 lo = g.origin_m + 0.5 * g.voxel_m;
    vec3 hi = g.origin_m + (vec3(g.res) - 0.5) * g.voxel_m;
    vec2 z = vec2(pc.min_depth_m, pc.max_depth_m);
    for (int a = 0; a < 3; ++a) {
        if (d[a] == 0.0) {
            if (c[a] < lo[a] || c[a] > hi[a]) return vec2(1.0, 0.0);
            continue;
        }
        float t0 = (lo[a] - c[a]) / d[a], t1 = (hi[a] - c[a]) / d[a];
        z = vec2(max(z.x, min(t0, t1)), min(z.y, max(t0, t1)));
    }
    return z;
}

// One secant step inside the bracket (z0, f0 > 0), (z1, f1 <= 0).
float refine(Grid g, vec3 c, vec3 d, float z0, float f0, float z1, float f1) {
    float z_hit = z0 + (z1 - z0) * f0 / (f0 - f1);
    float f_hit;
    if (!sample_tsdf(g, c + z_hit * d, f_hit) || f_hit == 0.0) return z_hit;
    if (f_hit > 0.0) return z_hit + (z1 - z_hit) * f_hit / (f_hit - f1);
    return z0 + (z_hit - z0) * f0 / (f0 - f_hit);
}

// Camera z of the first + to - crossing along c + z d, or 0.
float march(Grid g, vec3 c, vec3 d) {
    vec2 range = box_interval(g, c, d);
    float per_metre = 1.0 / length(d);
    float z = range.x, z_prev = 0.0, f_prev = 0.0, f;
    bool prev_ok = false;
    for (; z <= range.y; ) {
        bool ok = sample_tsdf(g, c + z * d, f);
        if (ok && prev_ok && f_prev > 0.0 && f <= 0.0) break;
        if (ok && prev_ok && f_prev < 0.0 && f > 0.0) return 0.0;
        prev_ok = ok;
        f_prev = f;
        z_prev = z;
        z += (ok && f > 0.0 ? max(g.voxel_m, 0.8 * f * pc.truncation_m) : g.voxel_m) * per_metre;
    }
    if (z > range.y) return 0.0;
    return refine(g, c, d, z_prev, f_prev, z, f);
}

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.res_width.w;
    if (px.x >= width || px.y >= pc.height) return;
    uint index = px.y * width + px.x;
    Grid g = Grid(pc.grid.xyz, pc.grid.w, pc.res_width.xyz);
    vec3 c = pc.T_world_cam[3].xyz;
    vec3 d = rotate_vector(pc.T_world_cam, backproject(pc.intr, vec2(px), 1.0));
    float z = march(g, c, d);
    vec3 grad;
    if (z > 0.0 && tsdf_gradient(g, c + z * d, grad) && dot(grad, grad) > 0.0) {
        vertex_w[index] = vec4(c + z * d, 1.0);
        normal_w[index] = vec4(normalize(grad), 1.0);
        depth_m[index] = z;
    } else {
        vertex_w[index] = INVALID_VEC4;
        normal_w[index] = INVALID_VEC4;
        depth_m[index] = 0.0;
    }
}
