// Shared by the marching_cubes_* kernels (except the scan): push constants, the word layout and
// voxel helpers. Include after tsdf_voxel.glsl.
//
// The volume's x rows are cut into 32-voxel words; word w covers voxels
// x = 32 * (w % words_x) + 0..31 of row (y, z) = ((w / words_x) % Y, w / (words_x * Y)).
// Per word, bit l of each flag word stands for voxel / cell x = 32 * (w % words_x) + l:
//   flags[w] = (A: active cells, Ex, Ey, Ez: edges along +x, +y, +z that get a vertex)
//   valid[w] = cells whose 8 corners are all observed (weight > min_weight)
// counts[w] = (vertices, triangles) of the word, scanned in place into first indices.
// Vertex order within a word: x edges by x, then y edges, then z edges.
#ifndef VKF_MARCHING_CUBES_GLSL
#define VKF_MARCHING_CUBES_GLSL

layout(push_constant) uniform Push {
    vec4 origin_size;     // origin_m xyz (corner of voxel 0), voxel_size_m
    uvec4 res;            // X, Y, Z, words_x
    uint word_count;      // words_x * Y * Z
    uint min_weight_raw;  // a voxel is observed when its unorm16 weight exceeds this
    uint has_color;       // 1: colour slabs are bound and vertex colours are written
    uint pad;
} pc;

const uint WORD_BITS = 32u;

uint word_id() { return gl_GlobalInvocationID.x; }

// Voxel coordinates of bit 0 of word w.
uvec3 word_origin(uint w) {
    uint row = w / pc.res.w;
    return uvec3((w - row * pc.res.w) * WORD_BITS, row % pc.res.y, row / pc.res.y);
}

uint word_of(uvec3 p) { return (p.y + pc.res.y * p.z) * pc.res.w + p.x / WORD_BITS; }

uint voxel_index(uvec3 p) { return p.x + pc.res.x * (p.y + pc.res.y * p.z); }

bool voxel_inside(uint voxel) { return (voxel & 0x8000u) != 0u; }

bool voxel_observed(uint voxel) { return (voxel >> 16) > pc.min_weight_raw; }

#endif
