// sparse_mc_vertices: marching cubes over the sparse map, step 3: writes one vertex per kept voxel
// edge (as marching_cubes_vertices: linear crossing of the TSDF zero between the two voxel
// centres, unit normal from central differences over observed neighbours, linear along the edge,
// pointing to positive TSDF; colour interpolated the same way), and each row's first vertex index
// (the block's scanned first index plus the rows before it in the block).
// Bindings: 0 keys (ivec4[]), 1 neighbors (uint[27 N]), 2..5 TSDF pool pages, 6..9 colour pool
//   pages (TSDF pages stand in without colour), 10 rows (uint[64 N]), 11 counts (uvec2[N]:
//   scanned first indices), 12 row_first (uint[64 N], written), 13 positions (float[3 V]),
//   14 normals (float[3 V]), 15 colours (uint[V], written when has_color).
// Push constants: sparse_mc.glsl Push (32 bytes).
// Specialisation constants: 0 page count, 2 page shift (tsdf_voxel.glsl TSDF_SLAB_COUNT, SLAB_SHIFT).
// Local size: 64, one workgroup per block at a time, one invocation per row.
// Reference: vkfusion.reference.marching_cubes.marching_cubes over the same voxels as a box
//   (vkfusion.reference.sparse_tsdf.to_dense); tests/shaders/test_sparse_marching_cubes.py compares
//   the mesh with that of the dense kernels, which are tested against it.
#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require

#define TSDF_BINDING 2
#define COLOR_BINDING 6
#define TSDF_READONLY
#define BLOCK_KEYS_BINDING 0
#define BLOCK_NEIGHBORS_BINDING 1
#include "tsdf_voxel.glsl"
#include "block_map.glsl"
#include "sparse_mc.glsl"

layout(std430, binding = 10) readonly buffer Rows { uint rows[]; };
layout(std430, binding = 11) readonly buffer Counts { uvec2 counts[]; };
layout(std430, binding = 12) writeonly buffer RowFirst { uint row_first[]; };
layout(std430, binding = 13) writeonly buffer Positions { float positions[]; };
layout(std430, binding = 14) writeonly buffer Normals { float normals[]; };
layout(std430, binding = 15) writeonly buffer Colors { uint colors[]; };

float tsdf_at(BlockRef anchor, ivec3 v) { return voxel_tsdf(load_world_voxel(anchor, v)); }

// One gradient component: central difference over observed neighbours, one-sided at a gap.
float gradient_axis(BlockRef anchor, ivec3 v, int axis, float centre) {
    ivec3 step = ivec3(axis == 0, axis == 1, axis == 2);
    float plus = centre, minus = centre, dist = 0.0;
    uint p = load_world_voxel(anchor, v + step);
    if (voxel_observed(p)) { plus = voxel_tsdf(p); dist += 1.0; }
    uint m = load_world_voxel(anchor, v - step);
    if (voxel_observed(m)) { minus = voxel_tsdf(m); dist += 1.0; }
    return dist > 0.0 ? (plus - minus) / dist : 0.0;
}

vec3 gradient(BlockRef anchor, ivec3 v, float centre) {
    return vec3(gradient_axis(anchor, v, 0, centre), gradient_axis(anchor, v, 1, centre),
                gradient_axis(anchor, v, 2, centre));
}

vec3 rgb_at(BlockRef anchor, ivec3 v) {
    uint s = slot_of(anchor, v);
    uint c = s == NO_BLOCK ? 0u : load_color(s * BLOCK_VOXELS + local_index(v));
    return vec3(float(c & 0xffu), float((c >> 8) & 0xffu), float((c >> 16) & 0xffu));
}

uint pack_rgb(vec3 c) {
    uvec3 q = uvec3(floor(c + 0.5));
    return q.r | (q.g << 8) | (q.b << 16) | 0xff000000u;
}

void emit_vertex(BlockRef anchor, uint index, ivec3 a, int axis) {
    ivec3 step = ivec3(axis == 0, axis == 1, axis == 2);
    ivec3 b = a + step;
    float fa = tsdf_at(anchor, a), fb = tsdf_at(anchor, b);
    float t = fa / (fa - fb);
    vec3 p = (vec3(a) + 0.5 + t * vec3(step)) * pc.geom.x;
    vec3 g = gradient(anchor, a, fa) * (1.0 - t) + gradient(anchor, b, fb) * t;
    float len = length(g);
    vec3 n = len > 0.0 ? g / len : vec3(step) * sign(fb - fa);
    for (uint c = 0u; c < 3u; ++c) {
        positions[3u * index + c] = p[c];
        normals[3u * index + c] = n[c];
    }
    if (pc.has_color != 0u) colors[index] = pack_rgb(rgb_at(anchor, a) * (1.0 - t) + rgb_at(anchor, b) * t);
}

void main() {
    for (uint slot = gl_WorkGroupID.x; slot < pc.block_count; slot += gl_NumWorkGroups.x) {
        BlockRef anchor = BlockRef(block_keys[slot].xyz, slot);
        ivec3 v0 = row_origin(anchor);
        uint r = ROWS * slot + gl_LocalInvocationID.x;
        uint f = rows[r];
        uvec2 total;
        uint index = counts[slot].x + workgroup_exclusive_sum(uvec2(bitCount(f >> 8), 0u), total).x;
        row_first[r] = index;
        for (int axis = 0; axis < 3; ++axis) {
            uint bits = (f >> (8u * uint(axis + 1))) & 0xffu;
            while (bits != 0u) {
                int l = findLSB(bits);
                bits &= bits - 1u;
                emit_vertex(anchor, index++, v0 + ivec3(l, 0, 0), axis);
            }
        }
    }
}
