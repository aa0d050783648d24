// depth_convert: raw 16-bit depth (two per uint, element 2k in the low half) to metres.
// depth_m[i] = raw[i] * inv_scale if depth_min_m <= that <= depth_max_m, else 0 (raw 0 gives 0).
// Bindings: 0 raw (uint[], read, ceil(count/2) words), 1 depth_m (float[], write, count).
// Push constants: float inv_scale (metres per raw unit); float depth_min_m; float depth_max_m;
//                 uint count (16 bytes).
// Local size: 256 x 1 x 1; each invocation converts the 4 pixels 4i..4i+3 (two raw words;
// dispatch ceil(count/4)), pixels from count on are skipped.
// Reference: vkfusion.reference.surface_measurement.depth_convert
#version 450

layout(local_size_x = 256) in;

layout(std430, binding = 0) readonly buffer Raw { uint raw[]; };
layout(std430, binding = 1) writeonly buffer DepthM { float depth_m[]; };

layout(push_constant) uniform Push {
    float inv_scale;
    float depth_min_m;
    float depth_max_m;
    uint count;
} pc;

float metres(uint value) {
    float d = float(value) * pc.inv_scale;
    return d >= pc.depth_min_m && d <= pc.depth_max_m ? d : 0.0;
}

void main() {
    uint first = 4u * gl_GlobalInvocationID.x;
    if (first >= pc.count) return;
    for (uint k = 0u; k < 4u; k += 2u) {
        uint i = first + k;
        if (i >= pc.count) return;
        uint word = raw[i >> 1];
        depth_m[i] = metres(word & 0xFFFFu);
        if (i + 1u < pc.count) depth_m[i + 1u] = metres(word >> 16);
    }
}
