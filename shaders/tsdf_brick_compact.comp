// tsdf_brick_compact: lists for tsdf_integrate the marked bricks (tsdf_brick_mark) and every
// occupied brick the frame's free space reaches (view_front.glsl: in view in front of the
// measured surface, so that what is no longer there is carved away).
// Bindings: 0 marks (uint[brick count]), 1 list (uint[brick count], linear brick indices, in no
//   particular order), 2 count (uint[1], number of listed bricks; the caller fills it with 0
//   first), 3 depth_m (float[W*H], metres, 0 = invalid), 4 brick occupancy flags (uint[brick
//   count], tsdf_voxel.glsl).
// Push constants: mat4 T_cam_world; vec4 intr (fx, fy, cx, cy); vec4 grid (origin_m xyz,
//   voxel_m); uvec4 bricks (BX, BY, BZ, brick count); uvec4 image (W, H, 0, 0) (128 bytes).
// Local size: 64 x 1 x 1, one invocation per brick; one atomicAdd per listed brick.
// Reference: vkfusion.reference.tsdf.listed_bricks (every listed brick once;
//   tests/shaders/test_tsdf_integrate.py)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

#include "camera.glsl"
#include "view_front.glsl"

const float BRICK_SIDE = 8.0;

layout(std430, binding = 0) readonly buffer Marks { uint marks[]; };
layout(std430, binding = 1) writeonly buffer List { uint list[]; };
layout(std430, binding = 2) buffer Count { uint count; };
layout(std430, binding = 3) readonly buffer Depth { float depth_m[]; };
layout(std430, binding = 4) readonly buffer Flags { uint brick_flag[]; };

layout(push_constant) uniform Push {
    mat4 T_cam_world;
    vec4 intr;
    vec4 grid;
    uvec4 bricks;
    uvec4 image;
} pc;

float depth_at(ivec2 px) { return depth_m[uint(px.y) * pc.image.x + uint(px.x)]; }

void main() {
    uint b = gl_GlobalInvocationID.x;
    if (b >= pc.bricks.w) return;
    if (marks[b] == 0u) {
        if (brick_flag[b] == 0u) return;
        uvec3 i = uvec3(b % pc.bricks.x, (b / pc.bricks.x) % pc.bricks.y, b / (pc.bricks.x * pc.bricks.y));
        float side = BRICK_SIDE * pc.grid.w;
        if (!cube_view_front(pc.T_cam_world, pc.grid.xyz + vec3(i) * side, side, pc.intr, ivec2(pc.image.xy))) return;
    }
    list[atomicAdd(count, 1u)] = b;
}
