// TSDF voxel storage shared by integration, raycast, render and marching cubes.
//
// A volume of resolution (X, Y, Z) stores voxel (i, j, k) at linear index i + X * (j + Y * k)
// (x fastest). Its centre is origin_m + (i + 0.5, j + 0.5, k + 0.5) * voxel_size_m.
// The voxels are split into up to 4 slabs of 2^25 voxels (128 MiB each at 4 bytes per voxel, the
// smallest maxStorageBufferRange Vulkan allows), slab s holding indices [s * 2^25, (s + 1) * 2^25).
// A voxel is one uint: low 16 bits the TSDF as snorm16 (+1 in front of the surface, -1 behind),
// high 16 bits the weight as unorm16 of weight / max_weight. An untouched voxel is 0x00007fff
// (TSDF +1, weight 0). Colour, when enabled, is a parallel set of slabs of packed RGBA8.
//
// Define TSDF_BINDING (first of 4 consecutive bindings) before including; define
// COLOR_BINDING as well to get the colour slabs. Define TSDF_READONLY for read-only access.
#ifndef VKF_TSDF_VOXEL_GLSL
#define VKF_TSDF_VOXEL_GLSL

#ifdef TSDF_READONLY
#define VKF_TSDF_ACCESS readonly
#else
#define VKF_TSDF_ACCESS
#endif

const uint SLAB_SHIFT = 25u;
const uint SLAB_MASK = (1u << SLAB_SHIFT) - 1u;
const uint EMPTY_VOXEL = 0x00007fffu;

layout(std430, binding = TSDF_BINDING + 0) VKF_TSDF_ACCESS buffer TsdfSlab0 { uint v[]; } tsdf_slab0;
layout(std430, binding = TSDF_BINDING + 1) VKF_TSDF_ACCESS buffer TsdfSlab1 { uint v[]; } tsdf_slab1;
layout(std430, binding = TSDF_BINDING + 2) VKF_TSDF_ACCESS buffer TsdfSlab2 { uint v[]; } tsdf_slab2;
layout(std430, binding = TSDF_BINDING + 3) VKF_TSDF_ACCESS buffer TsdfSlab3 { uint v[]; } tsdf_slab3;

uint load_voxel(uint index) {
    uint o = index & SLAB_MASK;
    switch (index >> SLAB_SHIFT) {
        case 0u: return tsdf_slab0.v[o];
        case 1u: return tsdf_slab1.v[o];
        case 2u: return tsdf_slab2.v[o];
        default: return tsdf_slab3.v[o];
    }
}

#ifndef TSDF_READONLY
void store_voxel(uint index, uint value) {
    uint o = index & SLAB_MASK;
    switch (index >> SLAB_SHIFT) {
        case 0u: tsdf_slab0.v[o] = value; break;
        case 1u: tsdf_slab1.v[o] = value; break;
        case 2u: tsdf_slab2.v[o] = value; break;
        default: tsdf_slab3.v[o] = value; break;
    }
}
#endif

// TSDF in [-1, 1] of a packed voxel.
float voxel_tsdf(uint voxel) { return float(int(voxel << 16) >> 16) / 32767.0; }
// Weight in [0, max_weight] of a packed voxel.
float voxel_weight(uint voxel, float max_weight) { return float(voxel >> 16) * (max_weight / 65535.0); }

uint pack_voxel(float tsdf, float weight, float max_weight) {
    int t = int(round(clamp(tsdf, -1.0, 1.0) * 32767.0));
    uint w = uint(round(clamp(weight / max_weight, 0.0, 1.0) * 65535.0));
    return (uint(t) & 0xffffu) | (w << 16);
}

#ifdef COLOR_BINDING
layout(std430, binding = COLOR_BINDING + 0) VKF_TSDF_ACCESS buffer ColorSlab0 { uint v[]; } color_slab0;
layout(std430, binding = COLOR_BINDING + 1) VKF_TSDF_ACCESS buffer ColorSlab1 { uint v[]; } color_slab1;
layout(std430, binding = COLOR_BINDING + 2) VKF_TSDF_ACCESS buffer ColorSlab2 { uint v[]; } color_slab2;
layout(std430, binding = COLOR_BINDING + 3) VKF_TSDF_ACCESS buffer ColorSlab3 { uint v[]; } color_slab3;

uint load_color(uint index) {
    uint o = index & SLAB_MASK;
    switch (index >> SLAB_SHIFT) {
        case 0u: return color_slab0.v[o];
        case 1u: return color_slab1.v[o];
        case 2u: return color_slab2.v[o];
        default: return color_slab3.v[o];
    }
}

#ifndef TSDF_READONLY
void store_color(uint index, uint value) {
    uint o = index & SLAB_MASK;
    switch (index >> SLAB_SHIFT) {
        case 0u: color_slab0.v[o] = value; break;
        case 1u: color_slab1.v[o] = value; break;
        case 2u: color_slab2.v[o] = value; break;
        default: color_slab3.v[o] = value; break;
    }
}
#endif
#endif

#endif
