// depth_pyramid: one pyramid step, 2x2 block average that respects discontinuities.
// Coarse pixel (x, y) covers fine pixels (2x+i, 2y+j), summed in the order (0,0), (1,0), (0,1),
// (1,1). The nearest valid pixel (smallest d > 0) is the reference; the output is the mean of the
// valid pixels within max_diff_m of it, or 0 when the block has no valid pixel. The rule treats
// the four pixels alike: a block across a depth edge takes the near side whichever pixel holds it.
// The paper's first valid pixel as the reference moved every edge the same way, and tracking
// drifted in yaw; leaving such blocks out lost the thin edges (door jambs) that hold a hall's
// axis (docs/benchmarks.md).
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
    float ref = 3.0e38;
    for (int k = 0; k < 4; ++k) ref = block[k] > 0.0 ? min(ref, block[k]) : ref;
    float sum = 0.0;
    float count = 0.0;
    for (int k = 0; k < 4; ++k) {
        bool use = block[k] > 0.0 && block[k] - ref <= pc.max_diff_m;
        sum += use ? block[k] : 0.0;
        count += use ? 1.0 : 0.0;
    }
    coarse_m[c.y * pc.coarse_w + c.x] = count > 0.0 ? sum / count : 0.0;
}
