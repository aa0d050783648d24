// tsdf_brick_mark: marks the bricks (8^3 voxels, tsdf_voxel.glsl) that tsdf_integrate may change
// for one depth image. A voxel is updated only when its centre projects to a valid pixel (nearest
// pixel) with |depth - z_cam| <= truncation, i.e. when it lies in that pixel's frustum piece
// between z = depth - truncation and depth + truncation. Each invocation takes one pixel, bounds
// that piece (pixel square dilated by 0.01 px, z range by 0.1 % of the truncation + 1e-6 m) by the
// world box of its 8 corners and marks every brick holding a voxel centre in the box (the box is
// dilated by 0.01 voxel). Conservative: a superset of the bricks the rule can touch.
// Bindings: 0 depth_m (float[W*H], metres, 0 = invalid), 1 marks (uint[brick count], 0 or 1; the
//   caller fills it with 0 first).
// Push constants: mat4 T_world_cam; vec4 intr (fx, fy, cx, cy); vec4 grid (origin_m xyz, voxel_m);
//   uvec4 res_width (X, Y, Z, W); uint height; float truncation_m; 2 x pad (128 bytes).
// Local size: 8 x 8 x 1, one invocation per pixel.
// Reference: vkfusion.reference.tsdf.integrate (the test checks marks cover every updated voxel)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 8, local_size_y = 8) in;

#include "tsdf_voxel.glsl"
#include "camera.glsl"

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

const float PIXEL_MARGIN = 0.51;
const float VOXEL_MARGIN = 0.01;

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.res_width.w;
    if (px.x >= width || px.y >= pc.height) return;
    float depth = depth_m[px.y * width + px.x];
    if (!(depth > 0.0)) return;
    float dz = pc.truncation_m * 1.001 + 1.0e-6;
    vec2 z = vec2(max(depth - dz, 0.0), depth + dz);
    vec3 lo = vec3(1.0e30), hi = vec3(-1.0e30);
    for (int c = 0; c < 8; ++c) {
        vec2 uv = vec2(px) + vec2((c & 1) != 0 ? PIXEL_MARGIN : -PIXEL_MARGIN,
                                  (c & 2) != 0 ? PIXEL_MARGIN : -PIXEL_MARGIN);
        vec3 p_w = transform_point(pc.T_world_cam, backproject(pc.intr, uv, z[c >> 2]));
        vec3 g = (p_w - pc.grid.xyz) / pc.grid.w - 0.5;  // voxel index coordinates of the centres
        lo = min(lo, g);
        hi = max(hi, g);
    }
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
