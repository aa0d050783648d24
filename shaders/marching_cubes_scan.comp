// marching_cubes_scan: exclusive prefix sum of uvec2 counts within blocks of 1024 entries, in
// place; each block's total goes to sums[block] (scanned in turn by the next level, then added
// back by marching_cubes_scan_add). Entries at or past `count` read as 0 and are not written.
// Bindings: 0 data (uvec2[], read/write), 1 sums (uvec2[ceil(count / 1024)], written).
// Push constants: uint count (4 bytes).
// Local size: 256; 4 consecutive entries per invocation; subgroup scans plus one serial pass
// over the subgroup totals (two barriers).
// Reference: numpy.cumsum (exclusive: minus the entry itself); tested through the mesh order of
//   vkfusion.reference.marching_cubes.marching_cubes (tests/shaders/test_marching_cubes.py).
#version 450
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require

layout(local_size_x = 256) in;

layout(std430, binding = 0) buffer Data { uvec2 data[]; };
layout(std430, binding = 1) writeonly buffer Sums { uvec2 sums[]; };

layout(push_constant) uniform Push {
    uint count;
} pc;

const uint PER_THREAD = 4u;
const uint BLOCK = 256u * PER_THREAD;

shared uvec2 subgroup_base[256];

void main() {
    uint first = gl_WorkGroupID.x * BLOCK + gl_LocalInvocationID.x * PER_THREAD;
    uvec2 v[PER_THREAD];
    uvec2 own = uvec2(0u);
    for (uint q = 0u; q < PER_THREAD; ++q) {
        v[q] = first + q < pc.count ? data[first + q] : uvec2(0u);
        own += v[q];
    }
    uvec2 before = subgroupExclusiveAdd(own);
    uvec2 total = subgroupAdd(own);
    if (subgroupElect()) subgroup_base[gl_SubgroupID] = total;
    barrier();
    if (gl_LocalInvocationID.x == 0u) {
        uvec2 run = uvec2(0u);
        for (uint s = 0u; s < gl_NumSubgroups; ++s) {
            uvec2 t = subgroup_base[s];
            subgroup_base[s] = run;
            run += t;
        }
        sums[gl_WorkGroupID.x] = run;
    }
    barrier();
    uvec2 run = subgroup_base[gl_SubgroupID] + before;
    for (uint q = 0u; q < PER_THREAD; ++q) {
        if (first + q < pc.count) data[first + q] = run;
        run += v[q];
    }
}
