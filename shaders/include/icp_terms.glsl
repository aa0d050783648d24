// Shared body of icp_reduce.comp and icp_reduce_shared.comp: bindings, push constants and the
// per-invocation accumulation of the point-to-plane normal equations (KinectFusion §3.5).
//
// Terms (ICP_TERMS = 30 floats per partial sum, the same layout as the final result):
//   0..20  J^T J, upper triangle row by row (00 01 02 03 04 05 11 12 .. 55)
//   21..26 J^T r
//   27     sum r^2 (m^2)
//   28     inlier count
//   29     valid live pixels (vertex and normal valid)
// with r = n_model . (v_w - v_model) and J = [((v_w - c) x n_model)^T, n_model^T], c the model
// camera centre in world (-R^T t of world_to_model). The host solves (J^T J) x = -(J^T r).
#ifndef VKF_ICP_TERMS_GLSL
#define VKF_ICP_TERMS_GLSL

#include "camera.glsl"
#include "maps.glsl"

#define ICP_TERMS 30
#define ICP_LOCAL_SIZE 64

layout(local_size_x = ICP_LOCAL_SIZE) in;

layout(std430, binding = 0) readonly buffer LiveVertex { vec4 live_vertex[]; };
layout(std430, binding = 1) readonly buffer LiveNormal { vec4 live_normal[]; };
layout(std430, binding = 2) readonly buffer ModelVertex { vec4 model_vertex[]; };
layout(std430, binding = 3) readonly buffer ModelNormal { vec4 model_normal[]; };
layout(std430, binding = 4) writeonly buffer Partial { float partial[]; };

layout(push_constant) uniform Push {
    vec4 cam_to_world[3];    // rows of T_est (live camera -> world)
    vec4 world_to_model[3];  // rows of T_model^-1 (world -> model camera)
    vec4 intr;               // fx, fy, cx, cy of the level
    uvec2 size;              // level width, height (live and model maps)
    float max_distance_m;
    float min_cos_angle;
} pc;

vec3 affine(vec4 rows[3], vec3 p) {
    vec4 h = vec4(p, 1.0);
    return vec3(dot(rows[0], h), dot(rows[1], h), dot(rows[2], h));
}

vec3 linear(vec4 rows[3], vec3 v) {
    return vec3(dot(rows[0].xyz, v), dot(rows[1].xyz, v), dot(rows[2].xyz, v));
}

// Model camera centre in world: -R^T t.
vec3 model_centre() {
    vec4 r[3] = pc.world_to_model;
    return -(r[0].w * r[0].xyz + r[1].w * r[1].xyz + r[2].w * r[2].xyz);
}

// Index of the model pixel that world point v_w projects to, or -1.
int associate(vec3 v_w) {
    vec3 p = affine(pc.world_to_model, v_w);
    if (!(p.z > 0.0)) return -1;
    vec2 px = project(pc.intr, p);
    vec2 hi = vec2(pc.size) - 0.5;
    if (!(px.x >= -0.5 && px.y >= -0.5 && px.x < hi.x && px.y < hi.y)) return -1;
    ivec2 q = ivec2(floor(px + 0.5));
    if (q.x >= int(pc.size.x) || q.y >= int(pc.size.y)) return -1;
    return q.y * int(pc.size.x) + q.x;
}

void add_pixel(inout float acc[ICP_TERMS], uint i, vec3 centre) {
    vec4 vc = live_vertex[i];
    vec4 nc = live_normal[i];
    if (!is_valid(vc) || !is_valid(nc)) return;
    acc[29] += 1.0;
    vec3 v_w = affine(pc.cam_to_world, vc.xyz);
    int j = associate(v_w);
    if (j < 0) return;
    vec4 vm = model_vertex[j];
    vec4 nm = model_normal[j];
    if (!is_valid(vm) || !is_valid(nm)) return;
    vec3 d = v_w - vm.xyz;
    vec3 n_w = linear(pc.cam_to_world, nc.xyz);
    if (!(dot(d, d) <= pc.max_distance_m * pc.max_distance_m) || !(dot(n_w, nm.xyz) >= pc.min_cos_angle)) return;
    float r = dot(nm.xyz, d);
    float J[6];
    vec3 jr = cross(v_w - centre, nm.xyz);
    J[0] = jr.x; J[1] = jr.y; J[2] = jr.z;
    J[3] = nm.x; J[4] = nm.y; J[5] = nm.z;
    int k = 0;
    for (int a = 0; a < 6; ++a)
        for (int b = a; b < 6; ++b) acc[k++] += J[a] * J[b];
    for (int a = 0; a < 6; ++a) acc[21 + a] += J[a] * r;
    acc[27] += r * r;
    acc[28] += 1.0;
}

// This invocation's sums over pixels gid, gid + stride, ... (grid-stride over the whole map).
void accumulate_invocation(out float acc[ICP_TERMS]) {
    for (int k = 0; k < ICP_TERMS; ++k) acc[k] = 0.0;
    vec3 centre = model_centre();
    uint n = pc.size.x * pc.size.y;
    uint stride = gl_NumWorkGroups.x * ICP_LOCAL_SIZE;
    for (uint i = gl_GlobalInvocationID.x; i < n; i += stride) add_pixel(acc, i, centre);
}

#endif
