// marching_cubes_classify: per 32-voxel word, marks the cells whose 8 corners are all observed
// (valid), those of them the surface crosses (active) with their triangle count, and the voxel
// edges along +x, +y, +z whose ends differ in sign (crossed; marching_cubes_edges keeps those a
// valid cell uses). Corner inside = TSDF < 0.
// Bindings: 0-3 TSDF slabs (read), 4 flags (uvec4[words]: A, crossed x, y, z; written),
//           5 valid (uint[words], written), 6 counts (uvec2[words]: .y = triangles; written),
//           7 case table (mc_table_buffer.glsl, read).
// Push constants: marching_cubes.glsl Push (48 bytes).
// Local size: 256; one invocation per word; walks the word's x run with a 2x2 column window.
// Reference: vkfusion.reference.marching_cubes.marching_cubes
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 256) in;

#define TSDF_BINDING 0
#define TSDF_READONLY
#include "tsdf_voxel.glsl"
#include "marching_cubes.glsl"
#define MC_TABLE_BINDING 7
#include "mc_table_buffer.glsl"

layout(std430, binding = 4) writeonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 5) writeonly buffer Valid { uint valid[]; };
layout(std430, binding = 6) writeonly buffer Counts { uvec2 counts[]; };

// The 4 voxels (y, z), (y+1, z), (y, z+1), (y+1, z+1) at one x: bit q = dy + 2 dz.
struct Column {
    uint inside;
    uint observed;
};

Column load_column(uvec3 p, bool has_y, bool has_z) {
    Column c = Column(0u, 0u);
    for (uint q = 0u; q < 4u; ++q) {
        uvec3 o = p + uvec3(0u, q & 1u, q >> 1);
        if (((q & 1u) == 1u && !has_y) || (q >= 2u && !has_z)) continue;
        uint v = load_voxel(voxel_index(o));
        c.inside |= uint(voxel_inside(v)) << q;
        c.observed |= uint(voxel_observed(v)) << q;
    }
    return c;
}

// Column bit q -> corner bit 2q (the corner's x bit is 0).
uint spread(uint q) { return (q & 1u) | ((q & 2u) << 1) | ((q & 4u) << 2) | ((q & 8u) << 3); }

void main() {
    uint w = word_id();
    if (w >= pc.word_count) return;
    uvec3 base = word_origin(w);
    bool has_y = base.y + 1u < pc.res.y, has_z = base.z + 1u < pc.res.z;
    uint run = min(WORD_BITS, pc.res.x - base.x);
    Column prev = load_column(base, has_y, has_z);
    uvec4 f = uvec4(0u);
    uint cells_valid = 0u, tris = 0u;
    for (uint l = 0u; l < run; ++l) {
        f.z |= uint(has_y && ((prev.inside ^ (prev.inside >> 1)) & 1u) != 0u) << l;
        f.w |= uint(has_z && ((prev.inside ^ (prev.inside >> 2)) & 1u) != 0u) << l;
        if (l + 1u == run && base.x + run == pc.res.x) break;
        Column next = load_column(base + uvec3(l + 1u, 0u, 0u), has_y, has_z);
        f.y |= ((prev.inside ^ next.inside) & 1u) << l;
        if (has_y && has_z && (prev.observed & next.observed) == 15u) {
            uint c = spread(prev.inside) | (spread(next.inside) << 1);
            cells_valid |= 1u << l;
            uint n = mc_tri_count(c);
            f.x |= uint(n != 0u) << l;
            tris += n;
        }
        prev = next;
    }
    flags[w] = f;
    valid[w] = cells_valid;
    counts[w] = uvec2(0u, tris);
}
