// icp_reduce_shared: first pass of the ICP reduction without subgroup arithmetic (fallback for
// devices that lack it). Each invocation sums its pixels' terms (grid-stride), stores them in
// shared memory, one barrier, then invocations 0..31 add the 64 rows and write the partial row.
// Bindings: as icp_reduce.comp (declared in shaders/include/icp_terms.glsl).
// Push constants: as icp_reduce.comp (128 bytes).
// Specialisation: as icp_reduce.comp. Term layout: shaders/include/icp_terms.glsl.
// Local size: 64 x 1 x 1; any number of workgroups.
// Reference: vkfusion.reference.icp.icp_reduce
#version 450
#extension GL_GOOGLE_include_directive : require

#include "icp_terms.glsl"

shared float invocation_sums[ICP_LOCAL_SIZE][ICP_TERMS];

void main() {
    float acc[ICP_TERMS];
    accumulate_invocation(acc);
    for (int k = 0; k < ICP_TERMS; ++k) invocation_sums[gl_LocalInvocationIndex][k] = acc[k];
    barrier();
    uint k = gl_LocalInvocationIndex;
    if (k >= ICP_TERMS) return;
    float sum = 0.0;
    for (uint s = 0; s < ICP_LOCAL_SIZE; ++s) sum += invocation_sums[s][k];
    partial[gl_WorkGroupID.x * ICP_TERMS + k] = sum;
}
