// marching_cubes_classify: per 32-voxel word, marks the cells whose 8 corners are all observed
// (valid), those of them the surface crosses (active) with their triangle count, and the voxel
// edges along +x, +y, +z whose ends differ in sign (crossed; marching_cubes_edges keeps those a
// valid cell uses). Corner inside = TSDF < 0.
// Bindings: 0-3 TSDF slabs (read), 4 flags (uvec4[words]: A, crossed x, y, z; written),
//           5 valid (uint[words], written), 6 counts (uvec2[words]: .y = triangles; written),
//           7 case table (mc_table_buffer.glsl, read).
// Push constants: marching_cubes.glsl Push (48 bytes).
// Local size: 256; one invocation per word; walks the word's x run with a 2x2 column window
// (one copy of the walk per slab, see load_tsdf_S below).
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

// Voxel loads specialised per slab. lavapipe runs both sides of every divergent branch (and all
// cases of load_voxel's switch) but skips a loop no invocation enters, so this kernel runs a copy
// of its walk per slab whose bound is zero unless all the voxels the invocation touches lie in
// that slab (slab 4 = straddles two slabs: load_voxel).
// load_tsdf_S reads slab S directly; S = 4 is the general load.
uint load_tsdf_0(uint index) { return tsdf_slab0.v[index & SLAB_MASK]; }
uint load_tsdf_1(uint index) { return tsdf_slab1.v[index & SLAB_MASK]; }
uint load_tsdf_2(uint index) { return tsdf_slab2.v[index & SLAB_MASK]; }
uint load_tsdf_3(uint index) { return tsdf_slab3.v[index & SLAB_MASK]; }
uint load_tsdf_4(uint index) { return load_voxel(index); }
#define MC_FOR_EACH_SLAB(M) M(0) M(1) M(2) M(3) M(4)

// The slab holding voxel indices first..last, or 4 when they straddle two.
uint slab_of_range(uint first, uint last) {
    uint s = first >> SLAB_SHIFT;
    return s == (last >> SLAB_SHIFT) ? s : 4u;
}

// The slab of the box lo..hi of voxels (clamped to the volume), or 4 when it straddles two.
uint slab_of_box(ivec3 lo, ivec3 hi) {
    ivec3 top = ivec3(pc.res.xyz) - 1;
    return slab_of_range(voxel_index(uvec3(clamp(lo, ivec3(0), top))), voxel_index(uvec3(clamp(hi, ivec3(0), top))));
}

// The 4 voxels (y, z), (y+1, z), (y, z+1), (y+1, z+1) at one x: bit q = dy + 2 dz.
struct Column {
    uint inside;
    uint observed;
};

// Column loader per slab: load_column_0 .. load_column_4 (rows past the volume read as absent).
#define DEFINE_LOAD_COLUMN(S)                                               \
    Column load_column_##S(uvec3 p, bool has_y, bool has_z) {                \
        Column c = Column(0u, 0u);                                           \
        for (uint q = 0u; q < 4u; ++q) {                                     \
            bool present = ((q & 1u) == 0u || has_y) && (q < 2u || has_z);   \
            uvec3 o = p + uvec3(0u, present ? q & 1u : 0u, present ? q >> 1 : 0u); \
            uint v = load_tsdf_##S(voxel_index(o));                               \
            c.inside |= uint(present && voxel_inside(v)) << q;               \
            c.observed |= uint(present && voxel_observed(v)) << q;           \
        }                                                                    \
        return c;                                                            \
    }
MC_FOR_EACH_SLAB(DEFINE_LOAD_COLUMN)

// Column bit q -> corner bit 2q (the corner's x bit is 0).
uint spread(uint q) { return (q & 1u) | ((q & 2u) << 1) | ((q & 4u) << 2) | ((q & 8u) << 3); }

struct Walk {
    uvec3 base;
    bool has_y, has_z;
    Column prev;
    uvec4 f;  // A, crossed x, y, z
    uint cells_valid;
    uint tris;
};

// Column `cur` at x = base.x + l (clamped to the volume): finishes voxel l - 1.
void walk_step(inout Walk w, uint l, Column cur) {
    if (l > 0u) {
        uint b = l - 1u;
        Column prev = w.prev;
        bool has_x = w.base.x + l < pc.res.x;
        w.f.z |= uint(w.has_y && ((prev.inside ^ (prev.inside >> 1)) & 1u) != 0u) << b;
        w.f.w |= uint(w.has_z && ((prev.inside ^ (prev.inside >> 2)) & 1u) != 0u) << b;
        w.f.y |= uint(has_x && ((prev.inside ^ cur.inside) & 1u) != 0u) << b;
        bool valid_cell = has_x && w.has_y && w.has_z && (prev.observed & cur.observed) == 15u;
        uint n = valid_cell ? mc_tri_count(spread(prev.inside) | (spread(cur.inside) << 1)) : 0u;
        w.cells_valid |= uint(valid_cell) << b;
        w.f.x |= uint(n != 0u) << b;
        w.tris += n;
    }
    w.prev = cur;
}

void main() {
    uint word = word_id();
    if (word >= pc.word_count) return;
    Walk w;
    w.base = word_origin(word);
    w.has_y = w.base.y + 1u < pc.res.y;
    w.has_z = w.base.z + 1u < pc.res.z;
    w.prev = Column(0u, 0u);
    w.f = uvec4(0u);
    w.cells_valid = 0u;
    w.tris = 0u;
    uint steps = min(WORD_BITS, pc.res.x - w.base.x) + 1u;
    uint slab = slab_of_box(ivec3(w.base), ivec3(w.base) + ivec3(steps - 1u, 1, 1));
#define WALK(S)                                                                         \
    for (uint l = slab == S ? 0u : steps; l < steps; ++l)                               \
        walk_step(w, l, load_column_##S(uvec3(min(w.base.x + l, pc.res.x - 1u), w.base.yz), w.has_y, w.has_z));
    MC_FOR_EACH_SLAB(WALK)
    flags[word] = w.f;
    valid[word] = w.cells_valid;
    counts[word] = uvec2(0u, w.tris);
}
