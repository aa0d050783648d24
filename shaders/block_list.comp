// block_list: lists for integration the blocks the last allocation rounds marked requested this
// frame (last_frame == 2 frame, block_alloc.glsl), roughly in slot order, and marks them listed
// (2 frame + 1): a repeated integration of the same frame (after the pool grew) lists only the
// blocks it newly reached.
// Bindings: 0 last_frame (uint[capacity]), 1 visible (uint[capacity]: listed slots, written),
//   2 stats (uint[16]: STAT_USED slots; STAT_VISIBLE listed, counted).
// Push constants: uvec4 (frame, 0, 0, 0) (16 bytes).
// Local size: 64; the workgroups loop over the slots with a grid stride, one atomicAdd per listed
// block.
// Reference: vkfusion.reference.sparse_tsdf.visible_blocks (tests/shaders/test_block_alloc.py)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

#include "block_stats.glsl"

layout(std430, binding = 0) buffer LastFrame { uint last_frame[]; };
layout(std430, binding = 1) writeonly buffer Visible { uint visible[]; };
layout(std430, binding = 2) buffer Stats { uint stats[]; };

layout(push_constant) uniform Push {
    uvec4 params;
} pc;

void main() {
    uint requested = 2u * pc.params.x;
    uint count = stats[STAT_USED];
    uint stride = gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    for (uint slot = gl_GlobalInvocationID.x; slot < count; slot += stride) {
        if (last_frame[slot] != requested) continue;
        last_frame[slot] = requested + 1u;
        visible[atomicAdd(stats[STAT_VISIBLE], 1u)] = slot;
    }
}
