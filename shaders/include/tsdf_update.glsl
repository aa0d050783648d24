// The per-voxel projective TSDF update (KinectFusion §3.3), written once for the dense and the
// sparse integration kernels. Include after camera.glsl and tsdf_voxel.glsl; the including kernel
// defines `float depth_at(ivec2 px)` (metres, 0 = invalid) for its depth image.
//
// Rule: a voxel of a listed brick / block (the bricks the band reaches and the stored ones the
// frame's free space reaches, view_front.glsl) whose centre (camera point p_c, z > 0) projects to
// a pixel (nearest) with valid depth and sdf = depth - z >= -truncation is averaged into the
// running Curless-Levoy mean with tsdf_obs = min(sdf / truncation, 1): in the band
// |sdf| <= truncation it is the truncated distance; in front of it +1 (free space), except that
// near the band (truncation < sdf <= FREE_SPACE_GATE_TRUNCATIONS truncations) the +1 only goes
// into a voxel whose stored TSDF is >= FREE_SPACE_MIN_TSDF (never observed voxels read +1).
// Colour is averaged only inside the band.
// Why the gate, and why only near the band: a voxel on the surface gets sdf = noise. Its
// observations beyond -truncation are dropped (occluded); if those just beyond +truncation were
// averaged in as +1, the two tails would not cancel and the zero crossing would move behind the
// surface by a share of the noise (5-7 mm for walls 3.5-4.5 m from a Kinect-class sensor at 4 cm
// truncation). Gated, both tails are dropped near the surface, while the voxels in front of the
// band (stored values near +1) are still carved, which the raycast needs to find the surface.
// Farther out the tail is negligible, so a +1 there is the measurement that the voxel is empty
// now: a surface that has gone (an object moved or removed) loses weight at the running
// average's rate and disappears, as in KinectFusion.
// Reference: vkfusion.reference.tsdf.integrate
#ifndef VKF_TSDF_UPDATE_GLSL
#define VKF_TSDF_UPDATE_GLSL

const uint FLAG_COS_DEPTH = 1u;   // w_obs = |cos θ| / depth instead of 1
const uint FLAG_COLOR = 2u;       // integrate colour
// The integration's options (FLAG_*), a specialisation constant: on lavapipe an option decided at
// run time costs its code on every voxel whether it is on or not.
layout(constant_id = 1) const uint INTEGRATE_FLAGS = 0u;
const float COLOR_WEIGHT_SCALE = 8.0;  // the colour weight is stored in the alpha byte in 1/8 units
const float FREE_SPACE_MIN_TSDF = 0.5;  // a +1 free-space observation near the band only updates voxels at or above this
const float FREE_SPACE_GATE_TRUNCATIONS = 2.5;  // ... near the band: sdf up to this many truncations

float depth_at(ivec2 px);

struct Observation {
    ivec2 px;     // the pixel the voxel projects to
    float sdf;    // depth - z_cam, metres
    float w_obs;  // weight of this observation (> 0)
    bool band;    // |sdf| <= truncation: colour is averaged too
    bool gated;   // truncation < sdf <= FREE_SPACE_GATE_TRUNCATIONS truncations: the free-space gate applies
};

// |cos θ| / depth (1 for a fronto-parallel surface at 1 m on the optical axis), normal from
// central differences of back-projected neighbours; 0 at the border or next to invalid depth.
float cos_depth_weight(vec4 intr, ivec2 image, ivec2 px, float depth) {
    if (px.x < 1 || px.y < 1 || px.x >= image.x - 1 || px.y >= image.y - 1) return 0.0;
    ivec2 ex = ivec2(1, 0), ey = ivec2(0, 1);
    float l = depth_at(px - ex), r = depth_at(px + ex), u = depth_at(px - ey), d = depth_at(px + ey);
    if (min(min(l, r), min(u, d)) <= 0.0) return 0.0;
    vec3 dx = backproject(intr, vec2(px + ex), r) - backproject(intr, vec2(px - ex), l);
    vec3 dy = backproject(intr, vec2(px + ey), d) - backproject(intr, vec2(px - ey), u);
    vec3 n = cross(dx, dy);
    vec3 ray = backproject(intr, vec2(px), depth);
    float len = length(n) * length(ray);
    return len > 0.0 ? abs(dot(n, ray)) / len / depth : 0.0;
}

// The observation of the voxel at camera point p_c; false when the rule leaves the voxel alone.
bool observe(vec3 p_c, vec4 intr, ivec2 image, float truncation_m, out Observation o) {
    o = Observation(ivec2(0), 0.0, 0.0, false, false);
    if (p_c.z <= 0.0) return false;
    o.px = ivec2(floor(project(intr, p_c) + 0.5));
    if (any(lessThan(o.px, ivec2(0))) || any(greaterThanEqual(o.px, image))) return false;
    float depth = depth_at(o.px);
    o.sdf = depth - p_c.z;
    if (!(depth > 0.0) || o.sdf < -truncation_m) return false;
    o.w_obs = (INTEGRATE_FLAGS & FLAG_COS_DEPTH) != 0u ? cos_depth_weight(intr, image, o.px, depth) : 1.0;
    o.band = o.sdf <= truncation_m;
    o.gated = !o.band && o.sdf <= FREE_SPACE_GATE_TRUNCATIONS * truncation_m;
    return o.w_obs > 0.0;
}

// The packed voxel after averaging in observation o (unchanged where the free-space gate says so).
uint tsdf_update(uint voxel, Observation o, float truncation_m, float max_weight) {
    if (o.gated && voxel_tsdf(voxel) < FREE_SPACE_MIN_TSDF) return voxel;
    float w = voxel_weight(voxel, max_weight);
    float tsdf = (w * voxel_tsdf(voxel) + o.w_obs * min(o.sdf / truncation_m, 1.0)) / (w + o.w_obs);
    return pack_voxel(tsdf, min(w + o.w_obs, max_weight), max_weight);
}

// The packed RGBA8 colour (alpha = colour weight in 1/8 units, capped at min(max_weight, 31.875))
// after averaging in rgba_obs with weight w_obs.
uint color_update(uint color, uint rgba_obs, float w_obs, float max_weight) {
    vec4 c = unpackUnorm4x8(color);
    float w = c.a * (255.0 / COLOR_WEIGHT_SCALE);
    vec3 rgb = (w * c.rgb + w_obs * unpackUnorm4x8(rgba_obs).rgb) / (w + w_obs);
    float w_new = min(min(w + w_obs, max_weight), 255.0 / COLOR_WEIGHT_SCALE);
    uvec4 q = uvec4(round(clamp(vec4(rgb, w_new * (COLOR_WEIGHT_SCALE / 255.0)), 0.0, 1.0) * 255.0));
    return q.r | (q.g << 8) | (q.b << 16) | (q.a << 24);
}

#endif
