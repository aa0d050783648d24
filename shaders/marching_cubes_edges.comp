// marching_cubes_edges: keeps the crossed voxel edges that at least one valid cell uses (those
// get a vertex) and counts them per word. An edge along +x at (x, y, z) is used by the cells
// (x, y-1..y, z-1..z); along +y by (x-1..x, y, z-1..z); along +z by (x-1..x, y-1..y, z).
// Bindings: 0 flags (uvec4[words]; .yzw crossed -> kept, in place), 1 valid (uint[words], read),
//           2 counts (uvec2[words]; .x = vertices written, .y kept).
// Push constants: marching_cubes.glsl Push (48 bytes).
// Local size: 256; one invocation per word.
// Reference: vkfusion.reference.marching_cubes.marching_cubes (its step
//   vkfusion.reference.marching_cubes._edge_needed)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 256) in;

#include "marching_cubes.glsl"

layout(std430, binding = 0) buffer Flags { uvec4 flags[]; };
layout(std430, binding = 1) readonly buffer Valid { uint valid[]; };
layout(std430, binding = 2) buffer Counts { uvec2 counts[]; };

// Valid cells of row (y - dy, z - dz) at word column wx (0 outside the volume).
uint valid_cells(uint wx, uvec3 base, uint dy, uint dz) {
    if (base.y < dy || base.z < dz) return 0u;
    return valid[word_of(uvec3(wx * WORD_BITS, base.y - dy, base.z - dz))];
}

// Bit l set when cell l or cell l-1 is set in `cells` (bit 31 of the word before for l = 0).
uint self_or_left(uint cells, uint cells_before) { return cells | (cells << 1) | (cells_before >> 31); }

void main() {
    uint w = word_id();
    if (w >= pc.word_count) return;
    uvec4 f = flags[w];
    if ((f.y | f.z | f.w) == 0u) {
        counts[w].x = 0u;
        return;
    }
    uvec3 base = word_origin(w);
    uint wx = base.x / WORD_BITS;
    uint c00 = valid_cells(wx, base, 0u, 0u), c10 = valid_cells(wx, base, 1u, 0u);
    uint c01 = valid_cells(wx, base, 0u, 1u), c11 = valid_cells(wx, base, 1u, 1u);
    uint b00 = 0u, b10 = 0u, b01 = 0u;
    if (wx > 0u) {
        b00 = valid_cells(wx - 1u, base, 0u, 0u);
        b10 = valid_cells(wx - 1u, base, 1u, 0u);
        b01 = valid_cells(wx - 1u, base, 0u, 1u);
    }
    f.y &= c00 | c10 | c01 | c11;
    f.z &= self_or_left(c00 | c01, b00 | b01);
    f.w &= self_or_left(c00 | c10, b00 | b10);
    flags[w] = f;
    counts[w].x = bitCount(f.y) + bitCount(f.z) + bitCount(f.w);
}
