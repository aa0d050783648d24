// tsdf_brick_mark: marks the bricks (8^3 voxels, tsdf_voxel.glsl) that tsdf_integrate visits for
// one depth image: every brick holding a voxel centre in the world box (dilated by VOXEL_MARGIN
// voxels) of a frustum piece of the image's truncation band (shaders/include/band_pieces.glsl).
// Conservative: a superset of the bricks the band reaches.
// Bindings: 0 depth_m (float[W*H], metres, 0 = invalid), 1 marks (uint[brick count], 0 or 1; the
//   caller fills it with 0 first).
// Push constants: mat4 T_world_cam; vec4 intr (fx, fy, cx, cy); vec4 grid (origin_m xyz, voxel_m);
//   uvec4 res_width (X, Y, Z, W); uint height; float truncation_m; 2 x pad (128 bytes).
// Local size: 8 x 8 x 1, one invocation per 2 x 2 block (dispatch ceil(W/2) x ceil(H/2)).
// Reference: vkfusion.reference.tsdf.mark_bricks
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 8, local_size_y = 8) in;

#include "tsdf_voxel.glsl"
#include "camera.glsl"
#include "band_pieces.glsl"

layout(std430, binding = 0) readonly buffer Depth { float depth_m[]; };
layout(std430, binding = 1) writeonly buffer Marks { uint marks[]; };

layout(push_constant) uniform Push {
    mat4 T_world_cam;
    vec4 intr;
    vec4 grid;
    uvec4 res_width;
    uint height;
    float truncation_m;
    float pad0;
    float pad1;
} pc;

const float VOXEL_MARGIN = 0.01;

float depth_at(ivec2 px) { return depth_m[uint(px.y) * pc.res_width.w + uint(px.x)]; }

// Marks the bricks holding a voxel centre in [lo, hi] (voxel index coordinates) dilated by
// VOXEL_MARGIN, clamped to the volume.
void visit_piece(vec3 lo, vec3 hi) {
    uvec3 res = pc.res_width.xyz;
    uvec3 bres = brick_res(res);
    vec3 top = vec3(res - 1u);
    if (any(greaterThan(lo, top + VOXEL_MARGIN)) || any(lessThan(hi, vec3(-VOXEL_MARGIN)))) return;
    uvec3 b0 = uvec3(clamp(lo - VOXEL_MARGIN, vec3(0.0), top)) >> BRICK_SHIFT;
    uvec3 b1 = uvec3(clamp(hi + VOXEL_MARGIN, vec3(0.0), top)) >> BRICK_SHIFT;
    for (uint bz = b0.z; bz <= b1.z; ++bz)
        for (uint by = b0.y; by <= b1.y; ++by)
            for (uint bx = b0.x; bx <= b1.x; ++bx) marks[bx + bres.x * (by + bres.y * bz)] = 1u;
}

void main() {
    uvec2 p0 = 2u * gl_GlobalInvocationID.xy;
    if (p0.x >= pc.res_width.w || p0.y >= pc.height) return;
    BandCamera cam = BandCamera(pc.T_world_cam, pc.intr, pc.grid, uvec2(pc.res_width.w, pc.height), pc.truncation_m);
    visit_band_pieces(cam, p0);
}
