// icp_reduce_final: second pass of the ICP reduction. Invocation k < 32 adds term k of every
// workgroup's partial row with Kahan compensation and writes result[k].
// Bindings: 0 partial (float[groups * 32], read), 1 result (float[32], written; host-readable).
// Push constants: uint groups (4 bytes).
// Local size: 32 x 1 x 1; one workgroup.
// Term layout: shaders/include/icp_terms.glsl.
// Reference: vkfusion.reference.icp.icp_reduce
#version 450

#define ICP_TERMS 32

layout(local_size_x = 32) in;

layout(std430, binding = 0) readonly buffer Partial { float partial[]; };
layout(std430, binding = 1) writeonly buffer Result { float result[]; };

layout(push_constant) uniform Push {
    uint groups;
} pc;

void main() {
    uint k = gl_LocalInvocationIndex;
    if (k >= ICP_TERMS) return;
    precise float sum = 0.0;
    precise float carry = 0.0;
    for (uint g = 0; g < pc.groups; ++g) {
        precise float y = partial[g * ICP_TERMS + k] - carry;
        precise float t = sum + y;
        carry = (t - sum) - y;
        sum = t;
    }
    result[k] = sum;
}
