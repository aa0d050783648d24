// sparse_mc_edges: marching cubes over the sparse map, step 2: keeps the crossed voxel edges that
// at least one valid cell uses (those get a vertex) and counts each block's vertices and
// triangles. An edge along +x at voxel (x, y, z) is used by the cells (x, y-1..y, z-1..z); along
// +y by (x-1..x, y, z-1..z); along +z by (x-1..x, y-1..y, z); cells of the -x/-y/-z neighbour
// blocks come through the neighbourhood (none in unallocated blocks).
// Bindings: 0 keys (ivec4[]), 1 neighbors (uint[27 N]), 2 rows (uint[64 N]; crossed -> kept, in
//   place), 3 cells (uint[64 N], read), 4 counts (uvec2[N]: (vertices, triangles) of each block).
// Push constants: sparse_mc.glsl Push (32 bytes).
// Local size: 64, one workgroup per block at a time, one invocation per row.
// Reference: vkfusion.reference.marching_cubes.marching_cubes over the same voxels as a box
//   (vkfusion.reference.sparse_tsdf.to_dense); tests/shaders/test_sparse_marching_cubes.py compares
//   the mesh with that of the dense kernels, which are tested against it.
#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require

#define BLOCK_KEYS_BINDING 0
#define BLOCK_NEIGHBORS_BINDING 1
#include "tsdf_voxel.glsl"
#include "block_map.glsl"
#include "sparse_mc.glsl"

layout(std430, binding = 2) buffer Rows { uint rows[]; };
layout(std430, binding = 3) readonly buffer Cells { uint cells[]; };
layout(std430, binding = 4) writeonly buffer Counts { uvec2 counts[]; };

// Valid cells of the row holding world voxel v (0 in unallocated blocks).
uint valid_cells(BlockRef anchor, ivec3 v) {
    uint s = slot_of(anchor, v);
    return s == NO_BLOCK ? 0u : cells[row_of(s, v & ivec3(BRICK_SIZE - 1u))] & 0xffu;
}

// Bit l set when cell l or cell l-1 is set in `row` (bit 7 of the row before for l = 0).
uint self_or_left(uint row, uint row_before) { return (row | (row << 1) | (row_before >> 7)) & 0xffu; }

void main() {
    for (uint slot = gl_WorkGroupID.x; slot < pc.block_count; slot += gl_NumWorkGroups.x) {
        BlockRef anchor = BlockRef(block_keys[slot].xyz, slot);
        ivec3 v0 = row_origin(anchor);
        uint r = ROWS * slot + gl_LocalInvocationID.x;
        uint f = rows[r];
        uint c00 = valid_cells(anchor, v0), c10 = valid_cells(anchor, v0 - ivec3(0, 1, 0));
        uint c01 = valid_cells(anchor, v0 - ivec3(0, 0, 1)), c11 = valid_cells(anchor, v0 - ivec3(0, 1, 1));
        ivec3 left = v0 - ivec3(int(BRICK_SIZE), 0, 0);
        uint b00 = valid_cells(anchor, left), b10 = valid_cells(anchor, left - ivec3(0, 1, 0));
        uint b01 = valid_cells(anchor, left - ivec3(0, 0, 1));
        uint ex = ((f >> 8) & 0xffu) & (c00 | c10 | c01 | c11);
        uint ey = ((f >> 16) & 0xffu) & self_or_left(c00 | c01, b00 | b01);
        uint ez = (f >> 24) & self_or_left(c00 | c10, b00 | b10);
        rows[r] = (f & 0xffu) | (ex << 8) | (ey << 16) | (ez << 24);
        uvec2 total;
        workgroup_exclusive_sum(uvec2(bitCount(ex) + bitCount(ey) + bitCount(ez), cells[r] >> 8), total);
        if (gl_LocalInvocationID.x == 0u) counts[slot] = total;
    }
}
