// icp_intensity_band: the intensity structure the photometric term of ICP compares: a level of the
// intensity pyramid minus the coarse band level (icp_intensity_downsample's means over 2^shift
// pixel blocks) sampled bilinearly at the pixel's centre, plus 0.5. Shading that changes with the
// viewpoint (a light carried with the camera), exposure offsets and vignetting vary slowly across
// the image and are removed; texture edges stay.
//   x_coarse = (x + 0.5) / 2^shift - 0.5, clamped to [0, coarse width - 1] (and y alike)
// Bindings: 0 intensity (float[w*h], the level), 1 coarse (float[cw*ch], the band level),
//           2 band (float[w*h], written).
// Push constants: uvec2 size (w, h); uvec2 coarse_size (cw, ch); uint shift (band level - level) (20 bytes).
// Local size: 8 x 8 x 1; one invocation per pixel, out-of-range invocations return.
// Reference: vkfusion.reference.icp_intensity.icp_intensity_band
#version 450

layout(local_size_x = 8, local_size_y = 8) in;

layout(std430, binding = 0) readonly buffer Intensity { float intensity[]; };
layout(std430, binding = 1) readonly buffer Coarse { float coarse[]; };
layout(std430, binding = 2) writeonly buffer Band { float band[]; };

layout(push_constant) uniform Push {
    uvec2 size;
    uvec2 coarse_size;
    uint shift;
} pc;

float coarse_at(ivec2 q) { return coarse[q.y * int(pc.coarse_size.x) + q.x]; }

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    if (p.x >= pc.size.x || p.y >= pc.size.y) return;
    vec2 hi = vec2(pc.coarse_size) - 1.0;
    vec2 x = clamp((vec2(p) + 0.5) / float(1u << pc.shift) - 0.5, vec2(0.0), hi);
    ivec2 q0 = ivec2(floor(x));
    ivec2 q1 = min(q0 + 1, ivec2(pc.coarse_size) - 1);
    vec2 f = x - vec2(q0);
    float low = mix(mix(coarse_at(q0), coarse_at(ivec2(q1.x, q0.y)), f.x),
                    mix(coarse_at(ivec2(q0.x, q1.y)), coarse_at(q1), f.x), f.y);
    band[p.y * pc.size.x + p.x] = intensity[p.y * pc.size.x + p.x] - low + 0.5;
}
