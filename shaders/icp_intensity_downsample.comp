// icp_intensity_downsample: halves an intensity image for the ICP intensity pyramid. Output pixel
// (u, v) is the mean of source pixels (2u..2u+1, 2v..2v+1), clamped to the source (a 1-pixel-wide
// source gives a 1-pixel-wide output).
// Bindings: 0 source (float[sw*sh]), 1 output (float[dw*dh], written).
// Push constants: uvec2 src_size (8 bytes).
// Output size: dw = max(1, sw / 2), dh = max(1, sh / 2).
// Local size: 8 x 8 x 1; one invocation per output pixel, out-of-range invocations return.
// Reference: vkfusion.reference.icp_intensity.icp_intensity_downsample
#version 450

layout(local_size_x = 8, local_size_y = 8) in;

layout(std430, binding = 0) readonly buffer Src { float src[]; };
layout(std430, binding = 1) writeonly buffer Dst { float dst[]; };

layout(push_constant) uniform Push {
    uvec2 src_size;
} pc;

void main() {
    uvec2 dst_size = max(pc.src_size / 2u, uvec2(1u));
    uvec2 o = gl_GlobalInvocationID.xy;
    if (o.x >= dst_size.x || o.y >= dst_size.y) return;
    uvec2 last = pc.src_size - 1u;
    float sum = 0.0;
    for (uint k = 0u; k < 4u; ++k) {
        uvec2 s = min(2u * o + uvec2(k & 1u, k >> 1u), last);
        sum += src[s.y * pc.src_size.x + s.x];
    }
    dst[o.y * dst_size.x + o.x] = 0.25 * sum;
}
