// TSDF voxel storage shared by integration, raycast, render and marching cubes.
//
// A volume of resolution (X, Y, Z) stores voxel (i, j, k) at linear index i + X * (j + Y * k)
// (x fastest). Its centre is origin_m + (i + 0.5, j + 0.5, k + 0.5) * voxel_size_m.
// The voxels are split into up to 4 slabs of 2^SLAB_SHIFT voxels, slab s holding indices
// [s * 2^SLAB_SHIFT, (s + 1) * 2^SLAB_SHIFT). The dense VoxelGrid keeps the default 2^25 (128 MiB at
// 4 bytes per voxel, the smallest maxStorageBufferRange Vulkan allows); the sparse pool sets the
// shift of its page size (constant_id 2, BlockMap::page_shift), as large as the device allows.
// A voxel is one uint: low 16 bits the TSDF as snorm16 (+1 in front of the surface, -1 behind),
// high 16 bits the weight as unorm16 of weight / max_weight. An untouched voxel is 0x00007fff
// (TSDF +1, weight 0). Colour, when enabled, is a parallel set of slabs of packed RGBA8.
//
// Bricks: the grid is also split into bricks of 8^3 voxels, brick (bx, by, bz) =
// (i, j, k) >> 3 at linear index bx + BX * (by + BY * bz), (BX, BY, BZ) = (res + 7) >> 3 (the last
// brick on an axis may be partial). The VoxelGrid keeps one uint occupancy flag per brick: non-zero
// once any of its voxels has been written with weight > 0 (weights never decrease, so the flag is
// exact; cleared with the voxels, recomputed after an upload).
//
// Define TSDF_BINDING (first of 4 consecutive bindings) before including to get the slabs; define
// COLOR_BINDING as well to get the colour slabs. Define TSDF_READONLY for read-only access.
// Define BRICK_BINDING to get the brick occupancy flags (read only with TSDF_READONLY).
#ifndef VKF_TSDF_VOXEL_GLSL
#define VKF_TSDF_VOXEL_GLSL

#ifdef TSDF_READONLY
#define VKF_TSDF_ACCESS readonly
#else
#define VKF_TSDF_ACCESS
#endif

// Number of slabs the volume really has; kernels built for one volume set it (constant_id 0) so
// that the compiler drops the slab selection where there is a single slab.
layout(constant_id = 0) const uint TSDF_SLAB_COUNT = 4u;

layout(constant_id = 2) const uint SLAB_SHIFT = 25u;
const uint SLAB_MASK = (1u << SLAB_SHIFT) - 1u;
const uint EMPTY_VOXEL = 0x00007fffu;

#ifdef TSDF_BINDING
layout(std430, binding = TSDF_BINDING + 0) VKF_TSDF_ACCESS buffer TsdfSlab0 { uint v[]; } tsdf_slab0;
layout(std430, binding = TSDF_BINDING + 1) VKF_TSDF_ACCESS buffer TsdfSlab1 { uint v[]; } tsdf_slab1;
layout(std430, binding = TSDF_BINDING + 2) VKF_TSDF_ACCESS buffer TsdfSlab2 { uint v[]; } tsdf_slab2;
layout(std430, binding = TSDF_BINDING + 3) VKF_TSDF_ACCESS buffer TsdfSlab3 { uint v[]; } tsdf_slab3;

uint load_voxel(uint index) {
    if (TSDF_SLAB_COUNT == 1u) return tsdf_slab0.v[index];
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
    if (TSDF_SLAB_COUNT == 1u) {
        tsdf_slab0.v[index] = value;
        return;
    }
    uint o = index & SLAB_MASK;
    switch (index >> SLAB_SHIFT) {
        case 0u: tsdf_slab0.v[o] = value; break;
        case 1u: tsdf_slab1.v[o] = value; break;
        case 2u: tsdf_slab2.v[o] = value; break;
        default: tsdf_slab3.v[o] = value; break;
    }
}
#endif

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

const uint BRICK_SHIFT = 3u;
const uint BRICK_SIZE = 1u << BRICK_SHIFT;

uvec3 brick_res(uvec3 res) { return (res + (BRICK_SIZE - 1u)) >> BRICK_SHIFT; }

#ifdef BRICK_BINDING
layout(std430, binding = BRICK_BINDING) VKF_TSDF_ACCESS buffer BrickFlags { uint brick_flag[]; };
#endif

#ifdef COLOR_BINDING
layout(std430, binding = COLOR_BINDING + 0) VKF_TSDF_ACCESS buffer ColorSlab0 { uint v[]; } color_slab0;
layout(std430, binding = COLOR_BINDING + 1) VKF_TSDF_ACCESS buffer ColorSlab1 { uint v[]; } color_slab1;
layout(std430, binding = COLOR_BINDING + 2) VKF_TSDF_ACCESS buffer ColorSlab2 { uint v[]; } color_slab2;
layout(std430, binding = COLOR_BINDING + 3) VKF_TSDF_ACCESS buffer ColorSlab3 { uint v[]; } color_slab3;

uint load_color(uint index) {
    if (TSDF_SLAB_COUNT == 1u) return color_slab0.v[index];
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
    if (TSDF_SLAB_COUNT == 1u) {
        color_slab0.v[index] = value;
        return;
    }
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
