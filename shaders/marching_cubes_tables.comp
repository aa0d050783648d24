// marching_cubes_tables: copies the generated case table (include/mc_tables.glsl) into a storage
// buffer, once per MarchingCubes; the other kernels read it there with mc_tri_count/mc_tri_edge.
// Bindings: 0 table (McTable of marching_cubes.glsl: uint tri_counts[32]; uvec2 tri_edges[256]).
// Push constants: none.
// Local size: 256; one invocation per case (the first 32 also copy a count word).
// Reference: vkfusion.reference.marching_cubes.triangle_table
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 256) in;

#define MC_TABLE_BINDING 0
#define MC_TABLE_WRITE
#include "mc_table_buffer.glsl"
#include "mc_tables.glsl"

void main() {
    uint c = gl_LocalInvocationID.x;
    mc_table.tri_edges[c] = MC_TRI_EDGES[c];
    if (c < 32u) mc_table.tri_counts[c] = MC_TRI_COUNTS[c];
}
