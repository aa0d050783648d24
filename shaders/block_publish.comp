// block_publish: gives each claim of the last allocation round (block_alloc.glsl) a pool slot:
// slot = stats[STAT_USED]++ below `capacity`, keys[slot] = the block, the claimed hash entry = slot,
// the slot marked requested this frame (last_frame = 2 frame; block_list lists it) and new. When the pool is full the entry goes back
// to empty and stats[STAT_POOL_FULL] counts the block (the host grows the pool and integrates the
// frame's missing blocks, or reports them when it cannot).
// Bindings: 0 table (uint[]), 1 keys (ivec4[capacity]), 2 last_frame (uint[capacity]), 3 stats
//   (uint[16]), 4 claims (uvec4[]: entry, block xyz), 5 new_blocks (uint[capacity]). A fresh slot's voxels are already empty (the pool is filled with empty
//   voxels when it is created, grown or reset).
// Push constants: uvec4 (frame, capacity, claims_cap, 0) (16 bytes).
// Local size: 64; the workgroups loop over the claims with a grid stride.
// Reference: vkfusion.reference.sparse_tsdf.visible_blocks (the allocated set;
//   tests/shaders/test_block_alloc.py)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

#define BLOCK_TABLE_BINDING 0
#define BLOCK_KEYS_BINDING 1
#define BLOCK_TABLE_WRITE
#define BLOCK_KEYS_WRITE
#include "tsdf_voxel.glsl"
#include "block_map.glsl"
#include "block_stats.glsl"

layout(std430, binding = 2) writeonly buffer LastFrame { uint last_frame[]; };
layout(std430, binding = 3) buffer Stats { uint stats[]; };
layout(std430, binding = 4) readonly buffer Claims { uvec4 claims[]; };
layout(std430, binding = 5) writeonly buffer NewBlocks { uint new_blocks[]; };

layout(push_constant) uniform Push {
    uvec4 params;
} pc;

void main() {
    uint frame = pc.params.x, capacity = pc.params.y;
    uint count = min(stats[STAT_CLAIMS], pc.params.z);
    uint stride = gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    for (uint n = gl_GlobalInvocationID.x; n < count; n += stride) {
        uvec4 c = claims[n];
        uint slot = atomicAdd(stats[STAT_USED], 1u);
        if (slot >= capacity) {
            atomicAdd(stats[STAT_USED], 0xffffffffu);  // undo: the count stays that of the slots handed out
            atomicAdd(stats[STAT_POOL_FULL], 1u);
            block_table[c.x] = EMPTY_ENTRY;
            continue;
        }
        block_keys[slot] = ivec4(ivec3(c.yzw), 0);
        last_frame[slot] = 2u * frame;
        new_blocks[atomicAdd(stats[STAT_NEW], 1u)] = slot;
        block_table[c.x] = slot;
    }
}
