// depth_convert: raw 16-bit depth (two per uint, element 2k in the low half) to metres.
// depth_m[i] = raw[i] * inv_scale if depth_min_m <= that <= depth_max_m, else 0 (raw 0 gives 0).
// Bindings: 0 raw (uint[], read, ceil(count/2) words), 1 depth_m (float[], write, count).
// Push constants: float inv_scale (metres per raw unit); float depth_min_m; float depth_max_m;
//                 uint count (16 bytes).
// Local size: 256 x 1 x 1; one invocation per pixel, out-of-range invocations return.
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

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    uint word = raw[i >> 1];
    uint value = (i & 1u) == 0u ? (word & 0xFFFFu) : (word >> 16);
    float d = float(value) * pc.inv_scale;
    bool valid = d >= pc.depth_min_m && d <= pc.depth_max_m;
    depth_m[i] = valid ? d : 0.0;
}
