// block_insert: enters the keys of slots first .. count - 1 into the block hash (block_map.glsl)
// (after an upload, a compaction or blocks brought back from host memory:
// vkf::SparseTsdfVolume::rebuild), and lists those slots as new so that block_neighbors links
// them. Keys are distinct from each other and from those already hashed, so each slot takes the
// first empty entry of its probe sequence with atomicCompSwap and nothing waits. For a whole
// rebuild the caller fills the table with EMPTY_ENTRY first and passes first = 0.
// Bindings: 0 table (uint[]), 1 keys (ivec4[capacity]), 2 stats (uint[16]: STAT_USED slots),
//   3 new_blocks (uint[capacity]).
// Push constants: uvec4 (table_mask, first, 0, 0) (16 bytes).
// Local size: 64; the workgroups loop over the slots with a grid stride.
// Reference: vkfusion.reference.sparse_tsdf.find_slot (tests/shaders/test_block_alloc.py)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

#define BLOCK_TABLE_BINDING 0
#define BLOCK_KEYS_BINDING 1
#define BLOCK_TABLE_WRITE
#include "tsdf_voxel.glsl"
#include "block_map.glsl"
#include "block_stats.glsl"

layout(std430, binding = 2) readonly buffer Stats { uint stats[]; };
layout(std430, binding = 3) writeonly buffer NewBlocks { uint new_blocks[]; };

layout(push_constant) uniform Push {
    uvec4 params;
} pc;

void main() {
    uint mask = pc.params.x;
    uint first = pc.params.y;
    uint count = stats[STAT_USED];
    uint stride = gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    for (uint slot = first + gl_GlobalInvocationID.x; slot < count; slot += stride) {
        uint e = block_hash(block_keys[slot].xyz) & mask;
        for (uint probe = 0u; probe <= mask; ++probe, e = (e + 1u) & mask)
            if (atomicCompSwap(block_table[e], EMPTY_ENTRY, slot) == EMPTY_ENTRY) break;
        new_blocks[slot - first] = slot;
    }
}
