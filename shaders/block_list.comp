// block_list: lists for integration the blocks the last allocation rounds marked requested this
// frame (last_frame == 2 frame, block_alloc.glsl) and every other allocated block the frame's
// free space reaches (view_front.glsl: blocks in view in front of the measured surface, so that
// what is no longer there is carved away), roughly in slot order, and marks them listed
// (2 frame + 1): a repeated integration of the same frame (after the pool grew) lists only the
// blocks it newly reached.
// Bindings: 0 last_frame (uint[capacity]), 1 visible (uint[capacity]: listed slots, written),
//   2 stats (uint[16]: STAT_USED slots; STAT_VISIBLE listed and STAT_VIEW_LISTED those of the free
//   space, counted), 3 keys (ivec4[capacity]: block coordinates), 4 depth_m (float[W*H], metres,
//   0 = invalid).
// Push constants: mat4 T_cam_world; vec4 intr (fx, fy, cx, cy); vec4 geom (voxel_m, 0, 0, 0);
//   uvec4 image_frame (W, H, frame, 0) (112 bytes).
// Local size: 64; the workgroups loop over the slots with a grid stride, one atomicAdd per listed
// block.
// Reference: vkfusion.reference.sparse_tsdf.listed_blocks (tests/shaders/test_block_alloc.py)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

#include "camera.glsl"
#include "view_front.glsl"
#include "block_stats.glsl"

const float BLOCK_SIDE = 8.0;

layout(std430, binding = 0) buffer LastFrame { uint last_frame[]; };
layout(std430, binding = 1) writeonly buffer Visible { uint visible[]; };
layout(std430, binding = 2) buffer Stats { uint stats[]; };
layout(std430, binding = 3) readonly buffer Keys { ivec4 block_keys[]; };
layout(std430, binding = 4) readonly buffer Depth { float depth_m[]; };

layout(push_constant) uniform Push {
    mat4 T_cam_world;
    vec4 intr;
    vec4 geom;
    uvec4 image_frame;
} pc;

float depth_at(ivec2 px) { return depth_m[uint(px.y) * pc.image_frame.x + uint(px.x)]; }

void main() {
    uint requested = 2u * pc.image_frame.z;
    float side = BLOCK_SIDE * pc.geom.x;
    ivec2 image = ivec2(pc.image_frame.xy);
    uint count = stats[STAT_USED];
    uint stride = gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    for (uint slot = gl_GlobalInvocationID.x; slot < count; slot += stride) {
        uint last = last_frame[slot];
        bool stored = last < requested;  // not requested by the band this frame
        if (last > requested ||
            (stored && !cube_view_front(pc.T_cam_world, vec3(block_keys[slot].xyz) * side, side, pc.intr, image)))
            continue;
        last_frame[slot] = requested + 1u;
        visible[atomicAdd(stats[STAT_VISIBLE], 1u)] = slot;
        if (stored) atomicAdd(stats[STAT_VIEW_LISTED], 1u);
    }
}
