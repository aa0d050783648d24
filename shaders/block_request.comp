// block_request: allocation step 1 of a sparse integration (vkf::BlockMap): requests every block
// (8^3 voxels, block_map.glsl) whose voxel centres the frustum pieces of the depth image's
// truncation band can reach (band_pieces.glsl; each piece's world box dilated by VOXEL_MARGIN
// voxels), with find_or_claim of block_alloc.glsl: found blocks are listed visible, new ones
// claimed, contended ones deferred to block_retry.
// Bindings: 0 depth_m (float[W*H], metres, 0 = invalid), 1..8 as block_alloc.glsl.
// Push constants: mat4 T_world_cam; vec4 intr (fx, fy, cx, cy); vec4 geom (voxel_m, truncation_m,
//   0, 0); uvec4 image_frame (W, H, frame, table_mask); uvec4 caps (claims_cap, deferred_cap,
//   stat_out, 0) (128 bytes).
// Local size: 8 x 8 x 1, one invocation per 2 x 2 pixel block (dispatch ceil(W/2) x ceil(H/2)).
// Reference: vkfusion.reference.tsdf.mark_bricks (resolution None: the blocks of the world grid)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 8, local_size_y = 8) in;

#define BLOCK_TABLE_BINDING 1
#define BLOCK_KEYS_BINDING 2
#define BLOCK_TABLE_WRITE
#include "tsdf_voxel.glsl"
#include "camera.glsl"
#include "band_pieces.glsl"
#include "block_map.glsl"
#include "block_alloc.glsl"

layout(std430, binding = 0) readonly buffer Depth { float depth_m[]; };

layout(push_constant) uniform Push {
    mat4 T_world_cam;
    vec4 intr;
    vec4 geom;
    uvec4 image_frame;
    uvec4 caps;
} pc;

const float VOXEL_MARGIN = 0.01;

float depth_at(ivec2 px) { return depth_m[uint(px.y) * pc.image_frame.x + uint(px.x)]; }

void visit_piece(vec3 lo, vec3 hi) {
    AllocParams a = AllocParams(pc.image_frame.z, pc.image_frame.w, pc.caps.x, pc.caps.y, pc.caps.z);
    ivec3 b0 = ivec3(floor(lo - VOXEL_MARGIN)) >> ivec3(BRICK_SHIFT);
    ivec3 b1 = ivec3(floor(hi + VOXEL_MARGIN)) >> ivec3(BRICK_SHIFT);
    for (int bz = b0.z; bz <= b1.z; ++bz)
        for (int by = b0.y; by <= b1.y; ++by)
            for (int bx = b0.x; bx <= b1.x; ++bx) request_block(ivec3(bx, by, bz), a);
}

void main() {
    uvec2 p0 = 2u * gl_GlobalInvocationID.xy;
    uvec2 image = pc.image_frame.xy;
    if (p0.x >= image.x || p0.y >= image.y) return;
    BandCamera cam = BandCamera(pc.T_world_cam, pc.intr, vec4(0.0, 0.0, 0.0, pc.geom.x), image, pc.geom.y);
    visit_band_pieces(cam, p0);
}
