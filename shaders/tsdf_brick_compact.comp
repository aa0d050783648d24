// tsdf_brick_compact: lists the marked bricks (tsdf_brick_mark) for tsdf_integrate.
// Bindings: 0 marks (uint[brick count]), 1 list (uint[brick count], linear brick indices, in no
//   particular order), 2 count (uint[1], number of listed bricks; the caller fills it with 0 first).
// Push constants: uint brick_count (4 bytes).
// Local size: 64 x 1 x 1, one invocation per brick; one atomicAdd per marked brick.
// Reference: vkfusion.reference.tsdf.mark_bricks (every marked brick listed once;
//   tests/shaders/test_tsdf_integrate.py)
#version 450

layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Marks { uint marks[]; };
layout(std430, binding = 1) writeonly buffer List { uint list[]; };
layout(std430, binding = 2) buffer Count { uint count; };

layout(push_constant) uniform Push {
    uint brick_count;
} pc;

void main() {
    uint b = gl_GlobalInvocationID.x;
    if (b >= pc.brick_count || marks[b] == 0u) return;
    list[atomicAdd(count, 1u)] = b;
}
