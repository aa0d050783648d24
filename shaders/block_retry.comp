// block_retry: allocation rounds 2.. of a sparse integration: the requests a previous round
// deferred (block_alloc.glsl) are made again; every claim of the previous round has been published
// since, so each round settles at least the requests that met it.
// Bindings: 0 deferred_in (ivec4[], block xyz), 1..7 as block_alloc.glsl.
// Push constants: uvec4 alloc (frame, table_mask, claims_cap, deferred_cap); uvec4 lists
//   (stat_in, stat_out, 0, 0) (32 bytes).
// Local size: 64; the workgroups loop over the deferred_in list with a grid stride.
// Reference: vkfusion.reference.sparse_tsdf.visible_blocks (the allocated set, with
//   shaders/block_request.comp; tests/shaders/test_block_alloc.py)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

#define BLOCK_TABLE_BINDING 1
#define BLOCK_KEYS_BINDING 2
#define BLOCK_TABLE_WRITE
#include "tsdf_voxel.glsl"
#include "block_map.glsl"
#include "block_alloc.glsl"

layout(std430, binding = 0) readonly buffer DeferredIn { ivec4 deferred_in[]; };

layout(push_constant) uniform Push {
    uvec4 alloc;
    uvec4 lists;
} pc;

void main() {
    AllocParams a = AllocParams(pc.alloc.x, pc.alloc.y, pc.alloc.z, pc.alloc.w, pc.lists.y);
    uint count = min(stats[pc.lists.x], pc.alloc.w);
    uint stride = gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    for (uint n = gl_GlobalInvocationID.x; n < count; n += stride) request_block(deferred_in[n].xyz, a);
}
