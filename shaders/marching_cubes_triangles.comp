// marching_cubes_triangles: writes the triangles of every active cell (table order, wound so that
// normals point to positive TSDF) as indices of the welded vertices: the vertex of edge e of cell
// p belongs to the voxel at p + start corner of e, and its index is that word's first vertex plus
// its rank in the word's kept-edge bits (x edges, then y, then z).
// Bindings: 0-3 TSDF slabs (read), 4 flags (uvec4[words], read),
//           5 counts (uvec2[words]: scanned first indices, read), 6 triangles (uint[3 F], written),
//           7 case table (mc_table_buffer.glsl, read).
// Push constants: marching_cubes.glsl Push (48 bytes).
// Local size: 256; one invocation per word, looping over its active cells.
// Reference: vkfusion.reference.marching_cubes.marching_cubes (its step
//   vkfusion.reference.marching_cubes._faces)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 256) in;

#define TSDF_BINDING 0
#define TSDF_READONLY
#include "tsdf_voxel.glsl"
#include "marching_cubes.glsl"
#define MC_TABLE_BINDING 7
#include "mc_table_buffer.glsl"

layout(std430, binding = 4) readonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 5) readonly buffer Counts { uvec2 counts[]; };
layout(std430, binding = 6) writeonly buffer Triangles { uint triangles[]; };

uint cell_case(uvec3 p) {
    uint c = 0u;
    for (uint n = 0u; n < 8u; ++n) {
        uvec3 o = p + uvec3(n & 1u, (n >> 1) & 1u, n >> 2);
        c |= uint(voxel_inside(load_voxel(voxel_index(o)))) << n;
    }
    return c;
}

// Offset of the start corner of edge e = 4 * axis + m (m's bits: the other axes, lower first).
uvec3 edge_start(uint e) {
    uint axis = e >> 2, lo = e & 1u, hi = (e >> 1) & 1u;
    if (axis == 0u) return uvec3(0u, lo, hi);
    if (axis == 1u) return uvec3(lo, 0u, hi);
    return uvec3(lo, hi, 0u);
}

uint vertex_index(uvec3 cell, uint e) {
    uvec3 owner = cell + edge_start(e);
    uint axis = e >> 2;
    uint w = word_of(owner);
    uvec4 f = flags[w];
    uint below = (1u << (owner.x % WORD_BITS)) - 1u;
    uint rank = bitCount(f[axis + 1u] & below);
    if (axis > 0u) rank += bitCount(f.y);
    if (axis > 1u) rank += bitCount(f.z);
    return counts[w].x + rank;
}

void main() {
    uint w = word_id();
    if (w >= pc.word_count) return;
    uint cells = flags[w].x;
    if (cells == 0u) return;
    uvec3 base = word_origin(w);
    uint tri = counts[w].y;
    while (cells != 0u) {
        uint l = uint(findLSB(cells));
        cells &= cells - 1u;
        uvec3 cell = base + uvec3(l, 0u, 0u);
        uint c = cell_case(cell);
        uint n = mc_tri_count(c);
        for (uint t = 0u; t < n; ++t, ++tri)
            for (uint v = 0u; v < 3u; ++v)
                triangles[3u * tri + v] = vertex_index(cell, mc_tri_edge(c, 3u * t + v));
    }
}
