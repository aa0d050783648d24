// The marching-cubes case table in a storage buffer (filled by marching_cubes_tables.comp from
// mc_tables.glsl, whose conventions it keeps). Define MC_TABLE_BINDING before including.
#ifndef VKF_MC_TABLE_BUFFER_GLSL
#define VKF_MC_TABLE_BUFFER_GLSL

#ifdef MC_TABLE_WRITE
#define VKF_MC_TABLE_ACCESS writeonly
#else
#define VKF_MC_TABLE_ACCESS readonly
#endif

layout(std430, binding = MC_TABLE_BINDING) VKF_MC_TABLE_ACCESS buffer McTable {
    uint tri_counts[32];   // nibble c & 7 of word c >> 3: triangles of case c
    uvec2 tri_edges[256];  // nibble n (x: 0..7, y: 8..15): edge n of case c's triangle list
} mc_table;

#ifndef MC_TABLE_WRITE
uint mc_tri_count(uint c) { return (mc_table.tri_counts[c >> 3] >> (4u * (c & 7u))) & 15u; }

uint mc_tri_edge(uint c, uint n) {
    uvec2 w = mc_table.tri_edges[c];
    return ((n < 8u ? w.x : w.y) >> (4u * (n & 7u))) & 15u;
}
#endif

#endif
