// tsdf_brick_mark: marks the bricks (8^3 voxels, tsdf_voxel.glsl) that tsdf_integrate may change
// for one depth image. A voxel is updated only when its centre projects to a valid pixel (nearest
// pixel) with |depth - z_cam| <= truncation, i.e. when it lies in that pixel's frustum piece
// between z = depth - truncation and depth + truncation. Each invocation takes a 2 x 2 pixel block.
// When the block's valid depths lie within one truncation of each other, it bounds the union of
// their pieces by the block's frustum piece (block square dilated by 0.01 px, z from the smallest
// depth - truncation to the largest + truncation, widened by 0.1 % of the truncation + 1e-6 m);
// otherwise (a depth edge) it bounds each pixel's piece alone. A piece is bounded by the world box
// of its 8 corners, and every brick holding a voxel centre in the box (dilated by 0.01 voxel) is
// marked. Conservative: a superset of the bricks the rule can touch.
// Bindings: 0 depth_m (float[W*H], metres, 0 = invalid), 1 marks (uint[brick count], 0 or 1; the
//   caller fills it with 0 first).
// Push constants: mat4 T_world_cam; vec4 intr (fx, fy, cx, cy); vec4 grid (origin_m xyz, voxel_m);
//   uvec4 res_width (X, Y, Z, W); uint height; float truncation_m; 2 x pad (128 bytes).
// Local size: 8 x 8 x 1, one invocation per 2 x 2 block (dispatch ceil(W/2) x ceil(H/2)).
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

// Marks the bricks of the world box of the frustum piece over pixels [uv_lo, uv_hi] (pixel
// centres, each dilated by PIXEL_MARGIN) and camera z in z.
void mark_piece(vec2 uv_lo, vec2 uv_hi, vec2 z) {
    vec3 lo = vec3(1.0e30), hi = vec3(-1.0e30);
    for (int c = 0; c < 8; ++c) {
        vec2 uv = vec2((c & 1) != 0 ? uv_hi.x + PIXEL_MARGIN : uv_lo.x - PIXEL_MARGIN,
                       (c & 2) != 0 ? uv_hi.y + PIXEL_MARGIN : uv_lo.y - PIXEL_MARGIN);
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

void main() {
    uint width = pc.res_width.w;
    uvec2 p0 = 2u * gl_GlobalInvocationID.xy;
    if (p0.x >= width || p0.y >= pc.height) return;
    uvec2 p1 = min(p0 + 1u, uvec2(width, pc.height) - 1u);
    float dz = pc.truncation_m * 1.001 + 1.0e-6;
    float depth[4];
    float d_lo = 1.0e30, d_hi = 0.0;
    for (int k = 0; k < 4; ++k) {
        uvec2 p = uvec2((k & 1) != 0 ? p1.x : p0.x, (k & 2) != 0 ? p1.y : p0.y);
        float d = depth_m[p.y * width + p.x];
        depth[k] = d > 0.0 ? d : 0.0;
        if (d > 0.0) {
            d_lo = min(d_lo, d);
            d_hi = max(d_hi, d);
        }
    }
    if (!(d_hi > 0.0)) return;
    if (d_hi - d_lo <= pc.truncation_m) {
        mark_piece(vec2(p0), vec2(p1), vec2(max(d_lo - dz, 0.0), d_hi + dz));
        return;
    }
    for (int k = 0; k < 4; ++k) {
        vec2 p = vec2((k & 1) != 0 ? p1.x : p0.x, (k & 2) != 0 ? p1.y : p0.y);
        if (depth[k] > 0.0) mark_piece(p, p, vec2(max(depth[k] - dz, 0.0), depth[k] + dz));
    }
}
