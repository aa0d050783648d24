// Shared body of icp_reduce.comp and icp_reduce_shared.comp: bindings, push constants and the
// per-invocation accumulation of the point-to-plane normal equations (KinectFusion §3.5), with
// the photometric term beside them when ICP_PHOTOMETRIC is 1.
//
// Terms (ICP_TERMS = 32 floats per partial sum, the same layout as the final result):
//   0..20  J^T J, upper triangle row by row (00 01 02 03 04 05 11 12 .. 55)
//   21..26 J^T r
//   27     sum r^2 (m^2, point-to-plane only)
//   28     inlier count
//   29     valid live pixels (vertex and normal valid)
//   30     sum r_I^2 of the photometric pixels (intensity^2, unweighted)
//   31     photometric pixels
// with r = n_model . (v_w - v_model) and J = [((v_w - c) x n_model)^T, n_model^T], c the model
// camera centre in world (-R^T t of world_to_model). The host solves (J^T J) x = -(J^T r).
//
// Photometric term (ICP_PHOTOMETRIC, constant_id 2): an inlier whose world point projects into the
// reference camera (binding 7, world_to_reference) at pixel coordinates q inside the reference map
// (bilinear support in the image) adds r_I = I_ref(q) - I_live(i) with J_I = [((v_w - c) x a)^T, a^T],
// a = R_ref^T (J_pi(p)^T grad I_ref(q)), p the point in the reference camera and J_pi the 2x3
// Jacobian of the projection: the same form as the point-to-plane term with a for n. Both terms
// share the sums, r_I weighted by ICP_PHOTOMETRIC_WEIGHT^2 (constant_id 3, metres of
// point-to-plane residual per unit intensity) times Huber's weight min(1, k / |r_I|) (k from
// binding 7, per level), and pixels with |r_I| above ICP_MAX_INTENSITY_DIFF (constant_id 4) are
// left out (occlusion, specular highlights). Both intensities are band-passed
// (icp_intensity_band.comp: slow shading and exposure changes removed). The reference
// map is an earlier frame's intensity (icp_intensity_gradient.comp) seen from T_reference, which
// may differ from T_model (vkfusion.icp keeps a reference while the camera stays near it); the
// live intensity is this frame's, both at the live level's size.
#ifndef VKF_ICP_TERMS_GLSL
#define VKF_ICP_TERMS_GLSL

#include "camera.glsl"
#include "maps.glsl"

#define ICP_TERMS 32
#define ICP_LOCAL_SIZE 64

layout(local_size_x = ICP_LOCAL_SIZE) in;

layout(std430, binding = 0) readonly buffer LiveVertex { vec4 live_vertex[]; };
layout(std430, binding = 1) readonly buffer LiveNormal { vec4 live_normal[]; };
layout(std430, binding = 2) readonly buffer ModelVertex { vec4 model_vertex[]; };
layout(std430, binding = 3) readonly buffer ModelNormal { vec4 model_normal[]; };
layout(std430, binding = 4) writeonly buffer Partial { float partial[]; };
layout(std430, binding = 5) readonly buffer LiveIntensity { float live_intensity[]; };
layout(std430, binding = 6) readonly buffer ReferenceIntensity { vec4 reference_intensity[]; };
layout(std430, binding = 7) readonly buffer Photometric {
    vec4 world_to_reference[3];  // rows of T_ref^-1
    vec4 photometric_kernel;     // x: Huber's threshold of the intensity residual at this level
};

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

// R^T v for the rotation R of rows[3].
vec3 linear_transposed(vec4 rows[3], vec3 v) {
    return v.x * rows[0].xyz + v.y * rows[1].xyz + v.z * rows[2].xyz;
}

// Model camera centre in world: -R^T t.
vec3 model_centre() {
    vec4 r[3] = pc.world_to_model;
    return -(r[0].w * r[0].xyz + r[1].w * r[1].xyz + r[2].w * r[2].xyz);
}

// The model maps are ICP_MODEL_SHIFT (constant_id 1) pyramid levels coarser than the live maps:
// max(1, size >> shift) pixels per side (0 = the same size). With level intrinsics
// cx_l = (cx + 0.5) / 2^l - 0.5, the nearest coarse pixel of live-level pixel q is q >> shift.
layout(constant_id = 1) const uint ICP_MODEL_SHIFT = 0u;

// Index of the model pixel that world point v_w projects to, or -1.
int associate(vec3 v_w) {
    vec3 p = affine(pc.world_to_model, v_w);
    vec2 px = project(pc.intr, p);
    vec2 hi = vec2(pc.size) - 0.5;
    bool inside = p.z > 0.0 && px.x >= -0.5 && px.y >= -0.5 && px.x < hi.x && px.y < hi.y;
    ivec2 q = min(ivec2(floor(inside ? px + 0.5 : vec2(0.0))), ivec2(pc.size) - 1);
    ivec2 model_size = max(ivec2(pc.size >> ICP_MODEL_SHIFT), ivec2(1));
    ivec2 m = min(q >> int(ICP_MODEL_SHIFT), model_size - 1);
    return inside ? m.y * model_size.x + m.x : -1;
}

// Correspondences are weighted by sigma(1 m)^2 / var(r), var(r) the variance that the live point's
// depth noise gives the point-to-plane residual r, when ICP_NOISE_WEIGHTS (constant_id 0) is 1;
// 0 gives the paper's unweighted sums. Noise of structured-light depth sensors (Nguyen et al.
// 2012): axial sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2 m, which moves the point p along its ray
// p / z, and lateral sigma_l = SIGMA_LATERAL_RAD z across the optical axis, so
//   var(r) = sigma_z^2 (n . p / z)^2 + sigma_l^2 (n_x^2 + n_y^2),
// p and the model normal n in the live camera frame. A surface facing the camera 1 m ahead weighs 1,
// one farther away less; one seen obliquely more, as the axial noise moves its points along it.
// The residual sum of squares stays unweighted (a health figure in m^2).
layout(constant_id = 0) const uint ICP_NOISE_WEIGHTS = 1u;
const float SIGMA_LATERAL_RAD = 0.8 / 585.0;  // 0.8 px at the Kinect's 585 px focal length

float noise_weight(vec3 p, vec3 n) {
    if (ICP_NOISE_WEIGHTS == 0u) return 1.0;
    float zs = max(p.z - 0.4, 0.0);
    float sigma_z = 0.0012 + 0.0019 * zs * zs;
    float sigma_l = SIGMA_LATERAL_RAD * p.z;
    float along = dot(n, p) / p.z;
    float var = sigma_z * sigma_z * along * along + sigma_l * sigma_l * dot(n.xy, n.xy);
    return 0.001884 * 0.001884 / max(var, 1e-12);
}

// Running sums of one invocation: J^T J as three 3x3 blocks (rotation/translation), J^T r, counts.
struct Sums {
    mat3 rr;
    mat3 rt;
    mat3 tt;
    vec3 br;
    vec3 bt;
    vec3 r2_inliers_valid;
    vec2 photometric_r2_count;
};

layout(constant_id = 2) const uint ICP_PHOTOMETRIC = 0u;
layout(constant_id = 3) const float ICP_PHOTOMETRIC_WEIGHT = 0.0;
layout(constant_id = 4) const float ICP_MAX_INTENSITY_DIFF = 0.0;

// Adds w J^T J and w J^T r for J = [jr, a], residual r.
void add_term(inout Sums s, vec3 jr, vec3 a, float r, float w) {
    vec3 wjr = w * jr, wa = w * a;
    s.rr += outerProduct(wjr, jr);
    s.rt += outerProduct(wjr, a);
    s.tt += outerProduct(wa, a);
    s.br += wjr * r;
    s.bt += wa * r;
}

// The photometric term of live pixel i (world point v_w, a point-to-plane inlier when ok).
void add_photometric(inout Sums s, uint i, vec3 v_w, vec3 centre, bool ok) {
    vec3 p = affine(world_to_reference, v_w);
    vec2 q = project(pc.intr, p);
    vec2 q0 = floor(q);
    bool inside = ok && p.z > 0.0 && q0.x >= 0.0 && q0.y >= 0.0 && q0.x + 1.0 < float(pc.size.x) &&
                  q0.y + 1.0 < float(pc.size.y);
    uint k = inside ? uint(q0.y) * pc.size.x + uint(q0.x) : 0u;
    vec2 f = q - q0;
    vec4 ref = mix(mix(reference_intensity[k], reference_intensity[k + (inside ? 1u : 0u)], f.x),
                   mix(reference_intensity[k + (inside ? pc.size.x : 0u)],
                       reference_intensity[k + (inside ? pc.size.x + 1u : 0u)], f.x), f.y);
    float r = ref.x - live_intensity[i];
    bool use = inside && abs(r) <= ICP_MAX_INTENSITY_DIFF;
    float z = use ? p.z : 1.0;
    vec3 jp = vec3(pc.intr.x * ref.y / z, pc.intr.y * ref.z / z,
                   -(pc.intr.x * ref.y * p.x + pc.intr.y * ref.z * p.y) / (z * z));
    vec3 a = use ? linear_transposed(world_to_reference, jp) : vec3(0.0);
    r = use ? r : 0.0;
    float huber = min(1.0, photometric_kernel.x / max(abs(r), 1e-12));
    add_term(s, cross(v_w - centre, a), a, r, ICP_PHOTOMETRIC_WEIGHT * ICP_PHOTOMETRIC_WEIGHT * huber);
    s.photometric_r2_count += vec2(r * r, use ? 1.0 : 0.0);
}

// Branch-free: every lane computes the terms, rejected lanes add zeros (SIMD-friendly on CPUs).
void add_pixel(inout Sums s, uint i, vec3 centre) {
    vec4 vc = live_vertex[i];
    vec4 nc = live_normal[i];
    bool live_ok = is_valid(vc) && is_valid(nc);
    vec3 v_w = affine(pc.cam_to_world, vc.xyz);
    vec3 n_w = linear(pc.cam_to_world, nc.xyz);
    int j = associate(v_w);
    vec4 vm = model_vertex[max(j, 0)];
    vec4 nm = model_normal[max(j, 0)];
    vec3 d = v_w - vm.xyz;
    bool ok = live_ok && j >= 0 && is_valid(vm) && is_valid(nm) &&
              dot(d, d) <= pc.max_distance_m * pc.max_distance_m && dot(n_w, nm.xyz) >= pc.min_cos_angle;
    vec3 n = ok ? nm.xyz : vec3(0.0);
    vec3 jr = ok ? cross(v_w - centre, n) : vec3(0.0);
    float r = ok ? dot(n, d) : 0.0;
    float w = ok ? noise_weight(vc.xyz, linear_transposed(pc.cam_to_world, n)) : 0.0;
    add_term(s, jr, n, r, w);
    s.r2_inliers_valid += vec3(r * r, ok ? 1.0 : 0.0, live_ok ? 1.0 : 0.0);
    if (ICP_PHOTOMETRIC != 0u) add_photometric(s, i, v_w, centre, ok);
}

// This invocation's sums over pixels gid, gid + stride, ... (grid-stride over the whole map),
// packed in the term layout above.
void accumulate_invocation(out float acc[ICP_TERMS]) {
    Sums s = Sums(mat3(0.0), mat3(0.0), mat3(0.0), vec3(0.0), vec3(0.0), vec3(0.0), vec2(0.0));
    vec3 centre = model_centre();
    uint n = pc.size.x * pc.size.y;
    uint stride = gl_NumWorkGroups.x * ICP_LOCAL_SIZE;
    for (uint i = gl_GlobalInvocationID.x; i < n; i += stride) add_pixel(s, i, centre);
    // outerProduct(a, b)[col][row] = a[row] * b[col]: rr[b][a] = jr_a jr_b, rt[b][a] = jr_a n_b.
    acc = float[ICP_TERMS](
        s.rr[0][0], s.rr[1][0], s.rr[2][0], s.rt[0][0], s.rt[1][0], s.rt[2][0],
        s.rr[1][1], s.rr[2][1], s.rt[0][1], s.rt[1][1], s.rt[2][1],
        s.rr[2][2], s.rt[0][2], s.rt[1][2], s.rt[2][2],
        s.tt[0][0], s.tt[1][0], s.tt[2][0],
        s.tt[1][1], s.tt[2][1],
        s.tt[2][2],
        s.br.x, s.br.y, s.br.z, s.bt.x, s.bt.y, s.bt.z,
        s.r2_inliers_valid.x, s.r2_inliers_valid.y, s.r2_inliers_valid.z,
        s.photometric_r2_count.x, s.photometric_r2_count.y);
}

#endif
