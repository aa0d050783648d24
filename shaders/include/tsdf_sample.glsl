// Trilinear sampling of the packed TSDF (tsdf_voxel.glsl must be included first).
// Grid geometry: origin_m is the corner of voxel (0, 0, 0); voxel (i, j, k) has its centre at
// origin_m + (i + 0.5, j + 0.5, k + 0.5) * voxel_m. A sample is defined only where all 8
// surrounding voxel centres exist and have weight > 0 (unobserved voxels are unknown, not surface).
// Reference: vkfusion.reference.raycast.sample_tsdf
#ifndef VKF_TSDF_SAMPLE_GLSL
#define VKF_TSDF_SAMPLE_GLSL

struct Grid {
    vec3 origin_m;
    float voxel_m;
    uvec3 res;
};

// Trilinear TSDF at world point p_w; false when a corner is outside the grid or unobserved.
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
    uint v000 = load_voxel(b);
    if ((v000 >> 16) == 0u) return false;  // one load decides most samples in unobserved space
    uint v100 = load_voxel(b + 1u);
    uint v010 = load_voxel(b + sy), v110 = load_voxel(b + sy + 1u);
    uint v001 = load_voxel(b + sz), v101 = load_voxel(b + sz + 1u);
    uint v011 = load_voxel(b + sz + sy), v111 = load_voxel(b + sz + sy + 1u);
    uint w = min(min(min(v000, v100), min(v010, v110)), min(min(v001, v101), min(v011, v111)));
    if ((w >> 16) == 0u) return false;
    float x00 = mix(voxel_tsdf(v000), voxel_tsdf(v100), a.x);
    float x10 = mix(voxel_tsdf(v010), voxel_tsdf(v110), a.x);
    float x01 = mix(voxel_tsdf(v001), voxel_tsdf(v101), a.x);
    float x11 = mix(voxel_tsdf(v011), voxel_tsdf(v111), a.x);
    f = mix(mix(x00, x10, a.y), mix(x01, x11, a.y), a.z);
    return true;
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
