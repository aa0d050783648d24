// tsdf_depth_range: largest valid depth of an image (bounds the z range tsdf_integrate walks).
// Bindings: 0 depth_m (float[W*H], metres, 0 = invalid), 1 max_depth (uint[1], float bits of the
//   largest depth; the caller fills it with 0 first; positive float bits order like uints).
// Push constants: uint pixel_count (4 bytes).
// Local size: 64 x 1 x 1; one invocation per pixel, a shared-memory max, one atomicMax per group.
// Reference: vkfusion.reference.tsdf.max_depth
#version 450

layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Depth { float depth_m[]; };
layout(std430, binding = 1) buffer MaxDepth { uint max_depth_bits; };

layout(push_constant) uniform Push {
    uint pixel_count;
} pc;

shared uint partial[64];

void main() {
    uint i = gl_GlobalInvocationID.x;
    uint l = gl_LocalInvocationID.x;
    float d = i < pc.pixel_count ? depth_m[i] : 0.0;
    partial[l] = d > 0.0 ? floatBitsToUint(d) : 0u;
    barrier();
    for (uint s = 32u; s > 0u; s >>= 1) {
        if (l < s) partial[l] = max(partial[l], partial[l + s]);
        barrier();
    }
    if (l == 0u && partial[0] != 0u) atomicMax(max_depth_bits, partial[0]);
}
