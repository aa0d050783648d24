// depth_pyramid: one pyramid step, 2x2 block average that respects discontinuities.
// Coarse pixel (x, y) covers fine pixels (2x+i, 2y+j), summed in the order (0,0), (1,0), (0,1),
// (1,1). The output is the mean of the valid pixels (d > 0) when they all lie within max_diff_m of
// one another (largest - smallest), and 0 when the block has no valid pixel or straddles a depth
// edge. The rule treats the four pixels alike: one that let the first valid pixel choose the side
// of an edge moved every edge the same way, and tracking drifted in yaw (docs/benchmarks.md).
// Bindings: 0 fine_m (float[], read, fine_w*fine_h), 1 coarse_m (float[], write, coarse_w*coarse_h).
// Push constants: uint fine_w, fine_h, coarse_w, coarse_h; float max_diff_m; float pad[3] (32 bytes).
// Local size: 16 x 8 x 1; one invocation per coarse pixel, out-of-image invocations return.
// Reference: vkfusion.reference.surface_measurement.pyramid_down
#version 450

layout(local_size_x = 16, local_size_y = 8) in;

layout(std430, binding = 0) readonly buffer Fine { float fine_m[]; };
layout(std430, binding = 1) writeonly buffer Coarse { float coarse_m[]; };

layout(push_constant) uniform Push {
    uint fine_w;
    uint fine_h;
    uint coarse_w;
    uint coarse_h;
    float max_diff_m;
    float pad0;
    float pad1;
    float pad2;
} pc;

void main() {
    uvec2 c = gl_GlobalInvocationID.xy;
    if (c.x >= pc.coarse_w || c.y >= pc.coarse_h) return;
    uint base = 2u * c.y * pc.fine_w + 2u * c.x;
    float block[4] = float[4](fine_m[base], fine_m[base + 1u], fine_m[base + pc.fine_w], fine_m[base + pc.fine_w + 1u]);
    float sum = 0.0;
    float count = 0.0;
    float lo = 3.0e38;
    float hi = 0.0;
    for (int k = 0; k < 4; ++k) {
        bool use = block[k] > 0.0;
        sum += use ? block[k] : 0.0;
        count += use ? 1.0 : 0.0;
        lo = use ? min(lo, block[k]) : lo;
        hi = max(hi, block[k]);
    }
    bool keep = count > 0.0 && hi - lo <= pc.max_diff_m;
    coarse_m[c.y * pc.coarse_w + c.x] = keep ? sum / count : 0.0;
}
