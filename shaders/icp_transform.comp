// icp_transform: applies a rigid transform to a vertex + normal map pair (e.g. camera frame ->
// world frame with T_world_cam, for frame-to-frame ICP). Valid pixels: vertex' = R v + t,
// normal' = R n (w = 1); invalid pixels (either map invalid) become vec4(0) in both outputs.
// Bindings: 0 vertex in (vec4[n]), 1 normal in, 2 vertex out (vec4[n], written), 3 normal out.
// Push constants: vec4 rows[3] (rows of the 3x4 transform); uint n; uint pad[3] (64 bytes).
// Local size: 64 x 1 x 1; one invocation per pixel, out-of-range invocations return.
// Reference: vkfusion.reference.icp.icp_transform
#version 450
#extension GL_GOOGLE_include_directive : require

#include "maps.glsl"

layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer VertexIn { vec4 vertex_in[]; };
layout(std430, binding = 1) readonly buffer NormalIn { vec4 normal_in[]; };
layout(std430, binding = 2) writeonly buffer VertexOut { vec4 vertex_out[]; };
layout(std430, binding = 3) writeonly buffer NormalOut { vec4 normal_out[]; };

layout(push_constant) uniform Push {
    vec4 rows[3];
    uint n;
    uint pad0;
    uint pad1;
    uint pad2;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.n) return;
    vec4 v = vertex_in[i];
    vec4 nrm = normal_in[i];
    if (!is_valid(v) || !is_valid(nrm)) {
        vertex_out[i] = INVALID_VEC4;
        normal_out[i] = INVALID_VEC4;
        return;
    }
    vec4 p = vec4(v.xyz, 1.0);
    vertex_out[i] = vec4(dot(pc.rows[0], p), dot(pc.rows[1], p), dot(pc.rows[2], p), 1.0);
    normal_out[i] = vec4(dot(pc.rows[0].xyz, nrm.xyz), dot(pc.rows[1].xyz, nrm.xyz), dot(pc.rows[2].xyz, nrm.xyz), 1.0);
}
