// raycast: surface prediction (KinectFusion §3.4). Marches each pixel's ray through the TSDF from
// the grid's entry (or min depth) to its exit (or max depth). Where the brick (8^3 voxels,
// tsdf_voxel.glsl) holding the sample's lowest trilinear corner voxel is unoccupied, no sample in
// it can be defined, and the ray jumps to 0.01 voxel past that brick's exit (the brick's box is
// shifted by half a voxel: it holds the points whose lowest corner lies in the brick). Elsewhere it
// steps max(voxel, 0.8 tsdf truncation) while the trilinear TSDF is positive and one voxel where it
// is unknown, finds the first + to - zero crossing (linear interpolation plus one secant
// refinement; a - to + crossing ends the ray), normal = normalised central-difference gradient.
// Depth hint (the surface prediction for tracking): when hint_window_m > 0, binding 8 holds W*H
// depths (the measured depth of the frame just integrated from this pose) and each pixel searches
// only camera z within hint_window_m of its own depth (where invalid, of the nearest valid one in
// its 3x3 neighbourhood: raycast_hint.glsl), and has no surface when that neighbourhood has none (right after integrating that depth the model
// surface lies within about one truncation of it). hint_window_m = 0: no hint, full rays.
// Bindings: 0 vertex (vec4[W*H], world, w = 1 hit / all 0 miss), 1 normal (vec4[W*H], world, same
//   rule), 2 depth_m (float[W*H], camera z, 0 = miss), 3..6 TSDF slabs (read only), 7 brick
//   occupancy flags (uint[brick count], read only), 8 hint depth (float[W*H] metres, 0 = none),
//   9 voxel (uint[W*H]: linear index of the voxel holding the hit, 0xffffffff = miss).
// Push constants: mat4 T_world_cam; vec4 intr (fx, fy, cx, cy); vec4 grid (origin_m xyz, voxel_m);
//   uvec4 res_size (X, Y, Z, W | H << 16); float hint_window_m; float truncation_m;
//   float min_depth_m; float max_depth_m (128 bytes).
// Local size: 8 x 8 x 1, one invocation per pixel.
// Reference: vkfusion.reference.raycast.raycast
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 8, local_size_y = 8) in;

#define TSDF_BINDING 3
#define BRICK_BINDING 7
#define TSDF_READONLY
#include "tsdf_voxel.glsl"
#include "tsdf_sample.glsl"
#include "camera.glsl"
#include "maps.glsl"
#include "raycast_hint.glsl"

layout(std430, binding = 0) writeonly buffer Vertex { vec4 vertex_w[]; };
layout(std430, binding = 1) writeonly buffer Normal { vec4 normal_w[]; };
layout(std430, binding = 2) writeonly buffer Depth { float depth_m[]; };
layout(std430, binding = 8) readonly buffer Hint { float hint_depth_m[]; };
layout(std430, binding = 9) writeonly buffer VoxelIndex { uint voxel_index[]; };


layout(push_constant) uniform Push {
    mat4 T_world_cam;
    vec4 intr;
    vec4 grid;
    uvec4 res_size;
    float hint_window_m;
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

const float BRICK_EXIT_MARGIN = 0.01;  // voxels past the exit of an empty brick

// A ray in voxel index coordinates of the lowest trilinear corner: o + z dv, with the per-axis
// reciprocal of dv (1e30 where dv is 0) and the brick face it leaves through (0 or BRICK_SIZE).
struct BrickRay {
    vec3 o;
    vec3 dv;
    vec3 inv_dv;
    vec3 exit_face;
};

// Camera z where the ray leaves the (half-voxel shifted) brick holding the lowest trilinear
// corner of its point at z (never less than z); occupied: that brick's flag.
float brick_exit(Grid g, BrickRay r, float z, out bool occupied) {
    uvec3 b = uvec3(clamp(floor(r.o + z * r.dv), vec3(0.0), vec3(g.res - 1u))) >> BRICK_SHIFT;
    uvec3 bres = brick_res(g.res);
    occupied = brick_flag[b.x + bres.x * (b.y + bres.y * b.z)] != 0u;
    vec3 t = (vec3(b * BRICK_SIZE) + r.exit_face - r.o) * r.inv_dv;
    return max(min(min(t.x, t.y), t.z), z);
}

// Camera z of the first + to - crossing along c + z d, or 0. On a SIMD CPU (lavapipe) every loop
// body runs with all lanes, masked, until the last lane is done, so skipping empty bricks (one flag
// load) and sampling occupied ones (8 voxel loads) are separate inner loops: a lane that skips
// does not pay for samples, and the outer loop runs once per occupied stretch of the ray.
float march(Grid g, vec3 c, vec3 d, vec2 window) {
    vec2 range = box_interval(g, c, d);
    range = vec2(max(range.x, window.x), min(range.y, window.y));
    float per_metre = 1.0 / length(d);
    vec3 dv = d / g.voxel_m;
    BrickRay r = BrickRay((c - g.origin_m) / g.voxel_m - 0.5, dv,
                          mix(vec3(1.0e30), 1.0 / dv, notEqual(dv, vec3(0.0))),
                          mix(vec3(0.0), vec3(BRICK_SIZE), greaterThan(dv, vec3(0.0))));
    float margin = BRICK_EXIT_MARGIN / length(dv);
    float z = range.x, z_prev = 0.0, f_prev = 0.0, f;
    bool prev_ok = false;
    while (z <= range.y) {
        bool occupied;
        while (z <= range.y) {
            float z_exit = brick_exit(g, r, z, occupied);
            if (occupied) break;
            z = z_exit + margin;
            prev_ok = false;
        }
        while (z <= range.y) {
            brick_exit(g, r, z, occupied);
            if (!occupied) break;
            bool ok = sample_tsdf(g, c + z * d, f);
            if (ok && prev_ok && f_prev > 0.0 && f <= 0.0) return refine(g, c, d, z_prev, f_prev, z, f);
            if (ok && prev_ok && f_prev < 0.0 && f > 0.0) return 0.0;
            prev_ok = ok;
            f_prev = f;
            z_prev = z;
            z += (ok && f > 0.0 ? max(g.voxel_m, 0.8 * f * pc.truncation_m) : g.voxel_m) * per_metre;
        }
    }
    return 0.0;
}

float hint_at(ivec2 px) { return hint_depth_m[uint(px.y) * (pc.res_size.w & 0xffffu) + uint(px.x)]; }

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.res_size.w & 0xffffu, height = pc.res_size.w >> 16;
    if (px.x >= width || px.y >= height) return;
    uint index = px.y * width + px.x;
    Grid g = Grid(pc.grid.xyz, pc.grid.w, pc.res_size.xyz);
    vec3 c = pc.T_world_cam[3].xyz;
    vec3 d = rotate_vector(pc.T_world_cam, backproject(pc.intr, vec2(px), 1.0));
    bool hinted = pc.hint_window_m > 0.0;
    float hint = nearest_hint(px, width, height);
    vec2 window = hinted ? vec2(hint - pc.hint_window_m, hint + pc.hint_window_m) : vec2(0.0, 1.0e30);
    float z = hinted && hint == 0.0 ? 0.0 : march(g, c, d, window);
    vec3 grad;
    if (z > 0.0 && tsdf_gradient(g, c + z * d, grad) && dot(grad, grad) > 0.0) {
        vertex_w[index] = vec4(c + z * d, 1.0);
        normal_w[index] = vec4(normalize(grad), 1.0);
        depth_m[index] = z;
        uvec3 i = uvec3(clamp(ivec3(floor((c + z * d - g.origin_m) / g.voxel_m)), ivec3(0), ivec3(g.res) - 1));
        voxel_index[index] = i.x + g.res.x * (i.y + g.res.y * i.z);
    } else {
        vertex_w[index] = INVALID_VEC4;
        normal_w[index] = INVALID_VEC4;
        depth_m[index] = 0.0;
        voxel_index[index] = 0xffffffffu;
    }
}
