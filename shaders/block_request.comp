// block_request: allocation step 1 of a sparse integration (vkf::BlockMap): requests every block
// (8^3 voxels, block_map.glsl) whose voxel centres the frustum pieces of the depth image's
// truncation band can reach (band_pieces.glsl; each piece's world box dilated by VOXEL_MARGIN
// voxels). Two variants (specialisation constant 1, CLAIMING), since lavapipe pays for every
// branch whether taken or not: the probing one (0) marks the blocks it finds requested and lists
// its 2 x 2 pixel block in `tiles` when one is missing; the claiming one (1) takes the listed
// pixel blocks and makes full requests (request_block of block_alloc.glsl: found blocks marked,
// new ones claimed, contended ones deferred to block_retry).
// Bindings: 0 depth_m (float[W*H], metres, 0 = invalid), 1..7 as block_alloc.glsl, 8 tiles
//   (uint[ceil(W/2) * ceil(H/2)]: x | y << 16 of listed pixel blocks; STAT_SLOW_TILES counts them).
// Push constants: mat4 T_world_cam; vec4 intr (fx, fy, cx, cy); vec4 geom (voxel_m, truncation_m,
//   0, 0); uvec4 image_frame (W, H, frame, table_mask); uvec4 caps (claims_cap, deferred_cap,
//   stat_out, 0) (128 bytes).
// Local size: 8 x 8 x 1; probing: one invocation per 2 x 2 pixel block (dispatch ceil(W/2) x
// ceil(H/2)); claiming: the workgroups loop over the listed pixel blocks.
// Reference: vkfusion.reference.sparse_tsdf.visible_blocks (vkfusion.reference.tsdf.mark_bricks
//   on the unbounded world block grid; tests/shaders/test_block_alloc.py)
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

layout(std430, binding = 8) buffer Tiles { uint tiles[]; };
layout(constant_id = 1) const uint CLAIMING = 0u;

const float VOXEL_MARGIN = 0.01;

float depth_at(ivec2 px) { return depth_m[uint(px.y) * pc.image_frame.x + uint(px.x)]; }

bool missing = false;

void visit_piece(vec3 lo, vec3 hi) {
    AllocParams a = AllocParams(pc.image_frame.z, pc.image_frame.w, pc.caps.x, pc.caps.y, pc.caps.z);
    ivec3 b0 = ivec3(floor(lo - VOXEL_MARGIN)) >> ivec3(BRICK_SHIFT);
    ivec3 b1 = ivec3(floor(hi + VOXEL_MARGIN)) >> ivec3(BRICK_SHIFT);
    for (int bz = b0.z; bz <= b1.z; ++bz)
        for (int by = b0.y; by <= b1.y; ++by)
            for (int bx = b0.x; bx <= b1.x; ++bx) {
                ivec3 b = ivec3(bx, by, bz);
                if (CLAIMING != 0u) {
                    request_block(b, a);
                    continue;
                }
                uint e;
                uint s = probe_block(b, a.table_mask, e);
                if (s >= CLAIMED_ENTRY) {
                    missing = true;
                } else if (last_frame[s] < 2u * a.frame) {
                    last_frame[s] = 2u * a.frame;
                }
            }
}

void visit_tile(uvec2 p0) {
    BandCamera cam = BandCamera(pc.T_world_cam, pc.intr, vec4(0.0, 0.0, 0.0, pc.geom.x), pc.image_frame.xy, pc.geom.y);
    visit_band_pieces(cam, p0);
}

void main() {
    if (CLAIMING != 0u) {
        uint count = stats[STAT_SLOW_TILES];
        uint stride = gl_NumWorkGroups.x * gl_WorkGroupSize.x * gl_WorkGroupSize.y;
        for (uint n = gl_WorkGroupID.x * 64u + gl_LocalInvocationIndex; n < count; n += stride)
            visit_tile(uvec2(tiles[n] & 0xffffu, tiles[n] >> 16));
        return;
    }
    uvec2 p0 = 2u * gl_GlobalInvocationID.xy;
    if (any(greaterThanEqual(p0, pc.image_frame.xy))) return;
    visit_tile(p0);
    if (missing) tiles[atomicAdd(stats[STAT_SLOW_TILES], 1u)] = p0.x | (p0.y << 16);
}
