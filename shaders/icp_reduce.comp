// icp_reduce: first pass of the ICP reduction (subgroup path). Each invocation sums the
// point-to-plane terms of its pixels (grid-stride), subgroupAdd folds each subgroup, one barrier,
// then invocations 0..31 add the subgroup sums and write this workgroup's partial row.
// Bindings: 0 live vertex (vec4[], camera frame), 1 live normal (vec4[], camera frame),
//           2 model vertex (vec4[], world), 3 model normal (vec4[], world; both ICP_MODEL_SHIFT
//           levels coarser than the live maps),
//           4 partial (float[groups * 32], written), 5 live intensity (float[], this level, band-passed),
//           6 reference intensity (vec4[], this level), 7 photometric (vec4[4]: rows of
//           T_reference^-1, then Huber's threshold in x; 5-7 read only when ICP_PHOTOMETRIC).
// Push constants: vec4 cam_to_world[3]; vec4 world_to_model[3]; vec4 intr; uvec2 size;
//                 float max_distance_m; float min_cos_angle (128 bytes).
// Specialisation: 0 ICP_NOISE_WEIGHTS, 1 ICP_MODEL_SHIFT, 2 ICP_PHOTOMETRIC, 3 ICP_PHOTOMETRIC_WEIGHT,
//                 4 ICP_MAX_INTENSITY_DIFF (shaders/include/icp_terms.glsl).
// Local size: 64 x 1 x 1; any number of workgroups (grid-stride loop).
// Term layout: shaders/include/icp_terms.glsl.
// Reference: vkfusion.reference.icp.icp_reduce
#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require

#include "icp_terms.glsl"

shared float subgroup_sums[ICP_LOCAL_SIZE][ICP_TERMS];

void main() {
    float acc[ICP_TERMS];
    accumulate_invocation(acc);
    for (int k = 0; k < ICP_TERMS; ++k) {
        float s = subgroupAdd(acc[k]);
        if (subgroupElect()) subgroup_sums[gl_SubgroupID][k] = s;
    }
    barrier();
    uint k = gl_LocalInvocationIndex;
    if (k >= ICP_TERMS) return;
    float sum = 0.0;
    for (uint s = 0; s < gl_NumSubgroups; ++s) sum += subgroup_sums[s][k];
    partial[gl_WorkGroupID.x * ICP_TERMS + k] = sum;
}
