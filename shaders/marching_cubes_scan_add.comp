// marching_cubes_scan_add: adds each 1024-entry block's scanned offset to its entries, turning
// per-block exclusive sums into global ones.
// Bindings: 0 data (uvec2[], read/write), 1 sums (uvec2[ceil(count / 1024)], read).
// Push constants: uint count (4 bytes).
// Local size: 256; 4 consecutive entries per invocation (one workgroup per block).
// Reference: numpy.cumsum, as shaders/marching_cubes_scan.comp.
#version 450

layout(local_size_x = 256) in;

layout(std430, binding = 0) buffer Data { uvec2 data[]; };
layout(std430, binding = 1) readonly buffer Sums { uvec2 sums[]; };

layout(push_constant) uniform Push {
    uint count;
} pc;

const uint PER_THREAD = 4u;

void main() {
    uvec2 offset = sums[gl_WorkGroupID.x];
    uint first = gl_GlobalInvocationID.x * PER_THREAD;
    for (uint q = 0u; q < PER_THREAD; ++q)
        if (first + q < pc.count) data[first + q] += offset;
}
