// Shared by the sparse_mc_* kernels (marching cubes over the blocks of the sparse map): push
// constants, the row layout and voxel helpers. Include after tsdf_voxel.glsl and block_map.glsl
// (with BLOCK_NEIGHBORS_BINDING).
//
// Each allocated block (slot s, block b) has 64 rows, row (y, z) = the 8 voxels x = 0..7 of local
// y, z, at row index 64 s + y + 8 z; one workgroup of 64 invocations takes a block, invocation
// y + 8 z its row. Bit x of each row word stands for voxel / cell x of the row; a cell's lowest
// corner is its voxel and its other corners may lie in the +x/+y/+z neighbour blocks, so seams
// weld: an edge's vertex belongs to the voxel it starts at, in whichever block that is.
//   rows[r] = A | Ex << 8 | Ey << 16 | Ez << 24: active cells, edges along +x, +y, +z that get a
//             vertex (crossed by classify, kept by edges when a valid cell uses them)
//   cells[r] = valid | triangles << 8: cells whose 8 corners are observed (weight > min_weight),
//             and the triangles of the row's active cells
//   block counts[s] = (vertices, triangles) of the block, scanned into first indices
//   row_first[r] = index of the row's first vertex (vertices; read by triangles)
// Vertex order: by block slot, then row, then x edges by x, y edges, z edges (as the dense words).
#ifndef VKF_SPARSE_MC_GLSL
#define VKF_SPARSE_MC_GLSL

layout(local_size_x = 64) in;

layout(push_constant) uniform Push {
    uint block_count;     // allocated blocks (slots 0 .. block_count - 1)
    uint min_weight_raw;  // a voxel is observed when its unorm16 weight exceeds this
    uint has_color;       // 1: colour pages are bound and vertex colours are written
    uint pad;
    vec4 geom;            // voxel_m, 0, 0, 0
} pc;

const uint ROWS = 64u;

uint row_of(uint slot, ivec3 local) { return ROWS * slot + uint(local.y) + BRICK_SIZE * uint(local.z); }

bool voxel_inside(uint voxel) { return (voxel & 0x8000u) != 0u; }
bool voxel_observed(uint voxel) { return (voxel >> 16) > pc.min_weight_raw; }

// World voxel of bit 0 of this invocation's row in `anchor`.
ivec3 row_origin(BlockRef anchor) {
    uint r = gl_LocalInvocationID.x;
    return anchor.block * int(BRICK_SIZE) + ivec3(0, int(r % BRICK_SIZE), int(r / BRICK_SIZE));
}

// Slot of the block holding world voxel v beside anchor (NO_BLOCK where unallocated).
uint slot_of(BlockRef anchor, ivec3 v) { return neighbor_slot(anchor, block_of_voxel(v) - anchor.block); }

// Exclusive prefix over the workgroup's 64 invocations and the total (two barriers; every
// invocation of the workgroup must call it).
shared uvec2 subgroup_sums[64];
uvec2 workgroup_exclusive_sum(uvec2 own, out uvec2 total) {
    uvec2 before = subgroupExclusiveAdd(own);
    uvec2 sum = subgroupAdd(own);  // with every lane active, not inside the elected branch
    if (subgroupElect()) subgroup_sums[gl_SubgroupID] = sum;
    barrier();
    uvec2 base = uvec2(0u);
    total = uvec2(0u);
    for (uint s = 0u; s < gl_NumSubgroups; ++s) {
        if (s < gl_SubgroupID) base += subgroup_sums[s];
        total += subgroup_sums[s];
    }
    barrier();
    return base + before;
}

#endif
