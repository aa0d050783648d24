// sparse_mc_triangles: marching cubes over the sparse map, step 4: writes the triangles of every
// active cell (table order, wound so that normals point to positive TSDF) as indices of the
// welded vertices: the vertex of edge e of cell p belongs to the voxel p + start corner of e (in
// this block or a +x/+y/+z neighbour), at its row's first index plus its rank in the row's kept
// edge bits (x edges, then y, then z).
// Bindings: 0 keys (ivec4[]), 1 neighbors (uint[27 N]), 2..5 TSDF pool pages, 6 rows (uint[64 N]),
//   7 cells (uint[64 N]), 8 counts (uvec2[N]: scanned first indices), 9 row_first (uint[64 N]),
//   10 triangles (uint[3 F], written), 11 case table (mc_table_buffer.glsl).
// Push constants: sparse_mc.glsl Push (32 bytes).
// Specialisation constants: 0 page count, 2 page shift (tsdf_voxel.glsl TSDF_SLAB_COUNT, SLAB_SHIFT).
// Local size: 64, one workgroup per block at a time, one invocation per row.
// Reference: vkfusion.reference.marching_cubes.marching_cubes over the same voxels as a box
//   (vkfusion.reference.sparse_tsdf.to_dense); tests/shaders/test_sparse_marching_cubes.py compares
//   the mesh with that of the dense kernels, which are tested against it.
#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require

#define TSDF_BINDING 2
#define TSDF_READONLY
#define BLOCK_KEYS_BINDING 0
#define BLOCK_NEIGHBORS_BINDING 1
#include "tsdf_voxel.glsl"
#include "block_map.glsl"
#include "sparse_mc.glsl"
#define MC_TABLE_BINDING 11
#include "mc_table_buffer.glsl"

layout(std430, binding = 6) readonly buffer Rows { uint rows[]; };
layout(std430, binding = 7) readonly buffer Cells { uint cells[]; };
layout(std430, binding = 8) readonly buffer Counts { uvec2 counts[]; };
layout(std430, binding = 9) readonly buffer RowFirst { uint row_first[]; };
layout(std430, binding = 10) writeonly buffer Triangles { uint triangles[]; };

uint cell_case(BlockRef anchor, ivec3 p) {
    uint c = 0u;
    for (uint n = 0u; n < 8u; ++n)
        c |= uint(voxel_inside(load_world_voxel(anchor, p + ivec3(n & 1u, (n >> 1) & 1u, n >> 2)))) << n;
    return c;
}

// Offset of the start corner of edge e = 4 * axis + m (m's bits: the other axes, lower first).
ivec3 edge_start(uint e) {
    int axis = int(e >> 2), lo = int(e & 1u), hi = int((e >> 1) & 1u);
    if (axis == 0) return ivec3(0, lo, hi);
    if (axis == 1) return ivec3(lo, 0, hi);
    return ivec3(lo, hi, 0);
}

uint vertex_index(BlockRef anchor, ivec3 cell, uint e) {
    ivec3 owner = cell + edge_start(e);
    uint axis = e >> 2;
    ivec3 local = owner & ivec3(BRICK_SIZE - 1u);
    uint r = row_of(slot_of(anchor, owner), local);
    uint f = rows[r];
    uint below = (1u << uint(local.x)) - 1u;
    uint rank = bitCount((f >> (8u * (axis + 1u))) & below);
    if (axis > 0u) rank += bitCount((f >> 8) & 0xffu);
    if (axis > 1u) rank += bitCount((f >> 16) & 0xffu);
    return row_first[r] + rank;
}

void main() {
    for (uint slot = gl_WorkGroupID.x; slot < pc.block_count; slot += gl_NumWorkGroups.x) {
        BlockRef anchor = BlockRef(block_keys[slot].xyz, slot);
        ivec3 v0 = row_origin(anchor);
        uint r = ROWS * slot + gl_LocalInvocationID.x;
        uvec2 total;
        uint tri = counts[slot].y + workgroup_exclusive_sum(uvec2(0u, cells[r] >> 8), total).y;
        uint cells_active = rows[r] & 0xffu;
        while (cells_active != 0u) {
            int l = findLSB(cells_active);
            cells_active &= cells_active - 1u;
            ivec3 cell = v0 + ivec3(l, 0, 0);
            uint c = cell_case(anchor, cell);
            uint n = mc_tri_count(c);
            for (uint t = 0u; t < n; ++t, ++tri)
                for (uint v = 0u; v < 3u; ++v) triangles[3u * tri + v] = vertex_index(anchor, cell, mc_tri_edge(c, 3u * t + v));
        }
    }
}
