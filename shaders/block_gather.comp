// block_gather: copies a box of world voxels out of the sparse map (for tsdf_region and the AR
// field): output voxel (x, y, z) of an X x Y x Z box is world voxel origin + (x, y, z), looked up
// in the block hash (block_map.glsl); voxels of unallocated blocks read as `empty`.
// Bindings: 0 out (uint[X*Y*Z], x fastest), 1 table, 2 keys, 3..6 pool pages (TSDF or colour).
// Push constants: ivec4 origin (world voxel index of output voxel 0, 0); uvec4 box (X, Y, Z,
//   table_mask); uvec4 fill (empty, 0, 0, 0) (48 bytes).
// Specialisation constants: 0 page count, 2 page shift (tsdf_voxel.glsl TSDF_SLAB_COUNT, SLAB_SHIFT).
// Local size: 64, one invocation per output voxel.
// Reference: vkfusion.reference.sparse_tsdf.region
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

#define TSDF_BINDING 3
#define TSDF_READONLY
#define BLOCK_TABLE_BINDING 1
#define BLOCK_KEYS_BINDING 2
#include "tsdf_voxel.glsl"
#include "block_map.glsl"

layout(std430, binding = 0) writeonly buffer Out { uint gathered[]; };

layout(push_constant) uniform Push {
    ivec4 origin;
    uvec4 box;
    uvec4 fill;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.x;
    uvec3 n = pc.box.xyz;
    if (i >= n.x * n.y * n.z) return;
    ivec3 v = pc.origin.xyz + ivec3(i % n.x, (i / n.x) % n.y, i / (n.x * n.y));
    uint slot = find_block(block_of_voxel(v), pc.box.w);
    gathered[i] = slot == NO_BLOCK ? pc.fill.x : load_voxel(slot * BLOCK_VOXELS + local_index(v));
}
