// icp_intensity_gradient: the reference intensity map of the photometric term of ICP: each pixel's
// intensity and its image gradient by central differences, one-sided at the border:
//   dI/du = (I(min(u + 1, w - 1), v) - I(max(u - 1, 0), v)) / max(min(u + 1, w - 1) - max(u - 1, 0), 1)
// and dI/dv alike (0 across a 1-pixel-wide image). Output vec4 (I, dI/du, dI/dv, 1) per pixel
// (intensity per pixel; w = 1 marks it valid, as maps.glsl's vertex maps).
// Bindings: 0 intensity (float[w*h]), 1 reference (vec4[w*h], written).
// Push constants: uvec2 size (8 bytes).
// Local size: 8 x 8 x 1; one invocation per pixel, out-of-range invocations return.
// Reference: vkfusion.reference.icp_intensity.icp_intensity_gradient
#version 450

layout(local_size_x = 8, local_size_y = 8) in;

layout(std430, binding = 0) readonly buffer Intensity { float intensity[]; };
layout(std430, binding = 1) writeonly buffer Reference { vec4 reference[]; };

layout(push_constant) uniform Push {
    uvec2 size;
} pc;

float at(uint u, uint v) { return intensity[v * pc.size.x + u]; }

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    if (p.x >= pc.size.x || p.y >= pc.size.y) return;
    uvec2 last = pc.size - 1u;
    uvec2 lo = uvec2(max(int(p.x) - 1, 0), max(int(p.y) - 1, 0));
    uvec2 hi = min(p + 1u, last);
    vec2 span = max(vec2(hi - lo), vec2(1.0));
    float du = (at(hi.x, p.y) - at(lo.x, p.y)) / span.x;
    float dv = (at(p.x, hi.y) - at(p.x, lo.y)) / span.y;
    reference[p.y * pc.size.x + p.x] = vec4(at(p.x, p.y), du, dv, 1.0);
}
