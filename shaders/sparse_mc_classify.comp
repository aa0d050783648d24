// sparse_mc_classify: marching cubes over the sparse map, step 1 (layout in sparse_mc.glsl): per
// row of 8 cells of a block, the cells whose 8 corners are observed (valid), those of them the
// surface crosses (active) with their triangle count, and the voxel edges along +x, +y, +z whose
// ends differ in sign (crossed; sparse_mc_edges keeps those a valid cell uses). Corners in the
// +x/+y/+z neighbour blocks are read through the neighbourhood; voxels of unallocated blocks are
// unobserved. Corner inside = TSDF < 0.
// Bindings: 0 keys (ivec4[]), 1 neighbors (uint[27 N]), 2..5 TSDF pool pages, 6 rows (uint[64 N],
//   written), 7 cells (uint[64 N], written), 8 case table (mc_table_buffer.glsl).
// Push constants: sparse_mc.glsl Push (32 bytes).
// Specialisation constants: 0 page count, 2 page shift (tsdf_voxel.glsl TSDF_SLAB_COUNT, SLAB_SHIFT).
// Local size: 64, one workgroup per block at a time (grid stride over the slots), one invocation
// per row.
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
#define MC_TABLE_BINDING 8
#include "mc_table_buffer.glsl"

layout(std430, binding = 6) writeonly buffer Rows { uint rows[]; };
layout(std430, binding = 7) writeonly buffer Cells { uint cells[]; };

// The 4 voxels (y, z), (y+1, z), (y, z+1), (y+1, z+1) at one x: bit q = dy + 2 dz.
struct Column {
    uint inside;
    uint observed;
};

Column load_column(BlockRef anchor, ivec3 v) {
    Column c = Column(0u, 0u);
    for (uint q = 0u; q < 4u; ++q) {
        uint voxel = load_world_voxel(anchor, v + ivec3(0, int(q & 1u), int(q >> 1)));
        c.inside |= uint(voxel_inside(voxel)) << q;
        c.observed |= uint(voxel_observed(voxel)) << q;
    }
    return c;
}

// Column bit q -> corner bit 2q (the corner's x bit is 0).
uint spread(uint q) { return (q & 1u) | ((q & 2u) << 1) | ((q & 4u) << 2) | ((q & 8u) << 3); }

void main() {
    for (uint slot = gl_WorkGroupID.x; slot < pc.block_count; slot += gl_NumWorkGroups.x) {
        BlockRef anchor = BlockRef(block_keys[slot].xyz, slot);
        ivec3 v0 = row_origin(anchor);
        Column prev = load_column(anchor, v0);
        uint cells_active = 0u, ex = 0u, ey = 0u, ez = 0u, valid = 0u, tris = 0u;
        for (uint x = 1u; x <= BRICK_SIZE; ++x) {
            Column cur = load_column(anchor, v0 + ivec3(int(x), 0, 0));
            uint b = x - 1u;
            ey |= ((prev.inside ^ (prev.inside >> 1)) & 1u) << b;
            ez |= ((prev.inside ^ (prev.inside >> 2)) & 1u) << b;
            ex |= ((prev.inside ^ cur.inside) & 1u) << b;
            bool ok = (prev.observed & cur.observed) == 15u;
            uint n = ok ? mc_tri_count(spread(prev.inside) | (spread(cur.inside) << 1)) : 0u;
            valid |= uint(ok) << b;
            cells_active |= uint(n != 0u) << b;
            tris += n;
            prev = cur;
        }
        uint r = ROWS * slot + gl_LocalInvocationID.x;
        rows[r] = cells_active | (ex << 8) | (ey << 16) | (ez << 24);
        cells[r] = valid | (tris << 8);
    }
}
