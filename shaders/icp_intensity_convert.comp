// icp_intensity_convert: a packed RGBA8 colour image to grey intensity in [0, 1] for the photometric
// term of ICP (level 0 of the live intensity pyramid): I = (0.299 r + 0.587 g + 0.114 b) / 255.
// Bindings: 0 colour (uint[count], packed RGBA8, r in the low byte), 1 intensity (float[count], written).
// Push constants: uint count (4 bytes).
// Local size: 256 x 1 x 1; one invocation per pixel, invocations from count on return.
// Reference: vkfusion.reference.icp_intensity.icp_intensity_convert
#version 450

layout(local_size_x = 256) in;

layout(std430, binding = 0) readonly buffer Colour { uint colour[]; };
layout(std430, binding = 1) writeonly buffer Intensity { float intensity[]; };

layout(push_constant) uniform Push {
    uint count;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    vec4 c = unpackUnorm4x8(colour[i]);
    intensity[i] = dot(c.rgb, vec3(0.299, 0.587, 0.114));
}
