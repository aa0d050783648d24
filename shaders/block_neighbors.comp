// block_neighbors: links the blocks allocated by the last integration into the neighbour table
// (block_map.glsl): each new block N looks up its 26 neighbours M in the hash and writes
// neighbors[N][n] = M and, for every allocated M, neighbors[M][26 - n] = N (the entry of M that
// points back at N; only N writes it, so there is no race).
// Bindings: 0 table (uint[]), 1 keys (ivec4[capacity]), 2 neighbors (uint[27 capacity]),
//   3 stats (uint[16]: STAT_NEW), 4 new_blocks (uint[capacity]).
// Push constants: uvec4 (table_mask, 0, 0, 0) (16 bytes).
// Local size: 64; the workgroups loop over the new blocks with a grid stride.
// Reference: vkfusion.reference.sparse_tsdf.neighbors (tests/shaders/test_block_alloc.py)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

#define BLOCK_TABLE_BINDING 0
#define BLOCK_KEYS_BINDING 1
#define BLOCK_NEIGHBORS_BINDING 2
#define BLOCK_NEIGHBORS_WRITE
#include "tsdf_voxel.glsl"
#include "block_map.glsl"
#include "block_stats.glsl"

layout(std430, binding = 3) readonly buffer Stats { uint stats[]; };
layout(std430, binding = 4) readonly buffer NewBlocks { uint new_blocks[]; };

layout(push_constant) uniform Push {
    uvec4 params;
} pc;

void main() {
    uint count = stats[STAT_NEW];
    uint stride = gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    for (uint i = gl_GlobalInvocationID.x; i < count; i += stride) {
        uint slot = new_blocks[i];
        ivec3 b = block_keys[slot].xyz;
        for (uint n = 0u; n < 27u; ++n) {
            uint m = n == SELF_NEIGHBOR ? slot : find_block(b + neighbor_offset(n), pc.params.x);
            block_neighbors[27u * slot + n] = m;
            if (m != NO_BLOCK) block_neighbors[27u * m + 26u - n] = slot;
        }
    }
}
