// Trilinear sampling of the packed TSDF (tsdf_voxel.glsl must be included first); the sparse map
// samples its blocks with trilinear_observed too (sparse_raycast.comp).
// Grid geometry: origin_m is the corner of voxel (0, 0, 0); voxel (i, j, k) has its centre at
// origin_m + (i + 0.5, j + 0.5, k + 0.5) * voxel_m. A sample interpolates its 8 surrounding voxel
// centres axis by axis over the observed ones (weight > 0; trilinear_observed); it is defined
// where the 8 centres exist and at least one is observed (unobserved voxels are unknown, not
// surface; requiring all 8 left holes around every missing depth pixel, at depth edges and on
// slanted surfaces).
// Reference: vkfusion.reference.raycast.sample_tsdf
#ifndef VKF_TSDF_SAMPLE_GLSL
#define VKF_TSDF_SAMPLE_GLSL

struct Grid {
    vec3 origin_m;
    float voxel_m;
    uvec3 res;
};

// Linear interpolation of two values of which at least one is known (the known one when only
// one is); false when neither is.
bool lerp_known(float f0, bool ok0, float f1, bool ok1, float t, out float f) {
    f = ok0 && ok1 ? mix(f0, f1, t) : (ok0 ? f0 : f1);
    return ok0 || ok1;
}

bool lerp_observed(uint v0, uint v1, float t, out float f) {
    return lerp_known(voxel_tsdf(v0), (v0 >> 16) != 0u, voxel_tsdf(v1), (v1 >> 16) != 0u, t, f);
}

// Trilinear interpolation over the observed of 8 packed corner voxels (corner n at offset
// (n & 1, (n >> 1) & 1, n >> 2), fractional position a in the cell), axis by axis: x, then y, then
// z, each lerp falling back to its one known end; false when no corner is observed.
bool trilinear_observed(uint v[8], vec3 a, out float f) {
    float e[4];
    bool e_ok[4];
    for (uint q = 0u; q < 4u; ++q) e_ok[q] = lerp_observed(v[2u * q], v[2u * q + 1u], a.x, e[q]);
    float fy[2];
    bool fy_ok[2];
    for (uint q = 0u; q < 2u; ++q) fy_ok[q] = lerp_known(e[2u * q], e_ok[2u * q], e[2u * q + 1u], e_ok[2u * q + 1u], a.y, fy[q]);
    return lerp_known(fy[0], fy_ok[0], fy[1], fy_ok[1], a.z, f);
}

// Trilinear TSDF at world point p_w over its observed corners; false when a corner is outside the
// grid or none is observed.
bool sample_tsdf(Grid g, vec3 p_w, out float f) {
    f = 0.0;
    vec3 c = (p_w - g.origin_m) / g.voxel_m - 0.5;
    vec3 c0 = floor(c);
    if (any(lessThan(c0, vec3(0.0))) || any(greaterThanEqual(c0 + 1.0, vec3(g.res)))) return false;
    uvec3 i = uvec3(c0);
    vec3 a = c - c0;
    uint sy = g.res.x;
    uint sz = g.res.x * g.res.y;
    uint b = i.x + sy * i.y + sz * i.z;
    uint v[8];
    for (uint n = 0u; n < 8u; ++n) v[n] = load_voxel(b + (n & 1u) + sy * ((n >> 1) & 1u) + sz * (n >> 2));
    return trilinear_observed(v, a, f);
}

// Central-difference gradient of the trilinear TSDF (step one voxel); false where undefined.
bool tsdf_gradient(Grid g, vec3 p_w, out vec3 grad) {
    grad = vec3(0.0);
    float fp, fm;
    for (int a = 0; a < 3; ++a) {
        vec3 h = vec3(0.0);
        h[a] = g.voxel_m;
        if (!sample_tsdf(g, p_w + h, fp) || !sample_tsdf(g, p_w - h, fm)) return false;
        grad[a] = fp - fm;
    }
    return true;
}

#endif
