// icp_downsample: halves a vertex + normal map pair (one frame, camera or world) for the ICP
// pyramids. Output pixel (u, v) covers source pixels (2u..2u+1, 2v..2v+1), clamped to the source
// (so a 1-pixel-wide source gives a 1-pixel-wide output). Rule: the output is valid only when all
// four vertices and normals are valid and every vertex lies within max_spread_m of their mean;
// then vertex = mean of the four, normal = normalised sum of the four (invalid if its length < 0.5,
// i.e. the normals disagree). Invalid outputs are vec4(0).
// Bindings: 0 source vertex (vec4[sw*sh]), 1 source normal, 2 output vertex (vec4[dw*dh]),
//           3 output normal (written).
// Push constants: uvec2 src_size; float max_spread_m; uint pad (16 bytes).
// Output size: dw = max(1, sw / 2), dh = max(1, sh / 2).
// Local size: 8 x 8 x 1; one invocation per output pixel, out-of-range invocations return.
// Reference: vkfusion.reference.icp.icp_downsample
#version 450
#extension GL_GOOGLE_include_directive : require

#include "maps.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

layout(std430, binding = 0) readonly buffer SrcVertex { vec4 src_vertex[]; };
layout(std430, binding = 1) readonly buffer SrcNormal { vec4 src_normal[]; };
layout(std430, binding = 2) writeonly buffer DstVertex { vec4 dst_vertex[]; };
layout(std430, binding = 3) writeonly buffer DstNormal { vec4 dst_normal[]; };

layout(push_constant) uniform Push {
    uvec2 src_size;
    float max_spread_m;
    uint pad;
} pc;

void main() {
    uvec2 dst_size = max(pc.src_size / 2u, uvec2(1u));
    uvec2 uv = gl_GlobalInvocationID.xy;
    if (uv.x >= dst_size.x || uv.y >= dst_size.y) return;
    uint out_index = uv.y * dst_size.x + uv.x;
    vec3 v[4];
    vec3 n_sum = vec3(0.0);
    vec3 v_sum = vec3(0.0);
    bool valid = true;
    for (uint k = 0u; k < 4u; ++k) {
        uvec2 s = min(2u * uv + uvec2(k & 1u, k >> 1u), pc.src_size - 1u);
        uint i = s.y * pc.src_size.x + s.x;
        vec4 vs = src_vertex[i];
        vec4 ns = src_normal[i];
        valid = valid && is_valid(vs) && is_valid(ns);
        v[k] = vs.xyz;
        v_sum += vs.xyz;
        n_sum += ns.xyz;
    }
    vec3 mean = 0.25 * v_sum;
    for (uint k = 0u; k < 4u; ++k) valid = valid && distance(v[k], mean) <= pc.max_spread_m;
    float n_len = length(n_sum);
    valid = valid && n_len >= 0.5;
    dst_vertex[out_index] = valid ? vec4(mean, 1.0) : INVALID_VEC4;
    dst_normal[out_index] = valid ? vec4(n_sum / n_len, 1.0) : INVALID_VEC4;
}
