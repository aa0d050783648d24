// vertex_normal_maps: camera-frame vertex and normal maps of one pyramid level.
// V(u,v) = backproject(intr, (u,v), d(u,v)) with w = 1 where d > 0, else (0,0,0,0).
// N(u,v) = normalize((V(u+1,v) - V(u-1,v)) x (V(u,v+1) - V(u,v-1))) (central differences),
// negated when N.V > 0 so that it faces the camera; (0,0,0,0) on the first and last column and
// row, when any of the four neighbours is invalid, or when the cross product is zero. Central
// differences treat left and right alike: the paper's forward differences give pixel u the normal
// of the surface between u and u + 1, which tilts the normals left of every depth edge and not
// those right of it, and tracking drifted in yaw (docs/benchmarks.md).
// Bindings: 0 depth_m (float[], read), 1 vertex_map (vec4[], write), 2 normal_map (vec4[], write);
//           each width*height.
// Push constants: vec4 intr (fx, fy, cx, cy in pixels of this level); uint width, height;
//                 uint pad[2] (32 bytes).
// Local size: 16 x 8 x 1; each invocation takes PIXELS_PER_INVOCATION (4) horizontally adjacent
// pixels (dispatch ceil(width/4) x height; lavapipe pays per workgroup), skipping outside ones.
// Reference: vkfusion.reference.surface_measurement.vertex_map,
//   vkfusion.reference.surface_measurement.normal_map
#version 450
#extension GL_GOOGLE_include_directive : require

#include "camera.glsl"
#include "maps.glsl"

layout(local_size_x = 16, local_size_y = 8) in;

layout(std430, binding = 0) readonly buffer Depth { float depth_m[]; };
layout(std430, binding = 1) writeonly buffer Vertices { vec4 vertex_map[]; };
layout(std430, binding = 2) writeonly buffer Normals { vec4 normal_map[]; };

layout(push_constant) uniform Push {
    vec4 intr;
    uint width;
    uint height;
    uint pad0;
    uint pad1;
} pc;

vec4 vertex_at(uvec2 p) {
    float d = depth_m[p.y * pc.width + p.x];
    return d > 0.0 ? vec4(backproject(pc.intr, vec2(p), d), 1.0) : INVALID_VEC4;
}

vec4 normal_from(vec4 v, vec4 left, vec4 right, vec4 up, vec4 down) {
    if (!is_valid(v) || !is_valid(left) || !is_valid(right) || !is_valid(up) || !is_valid(down)) return INVALID_VEC4;
    vec3 n = cross(right.xyz - left.xyz, down.xyz - up.xyz);
    float len2 = dot(n, n);
    if (!(len2 > 0.0)) return INVALID_VEC4;
    n *= inversesqrt(len2);
    return vec4(dot(n, v.xyz) > 0.0 ? -n : n, 1.0);
}

const uint PIXELS_PER_INVOCATION = 4u;

void main() {
    uvec2 p0 = uvec2(gl_GlobalInvocationID.x * PIXELS_PER_INVOCATION, gl_GlobalInvocationID.y);
    if (p0.x >= pc.width || p0.y >= pc.height) return;
    bool inner_row = p0.y > 0u && p0.y + 1u < pc.height;
    vec4 left = p0.x > 0u ? vertex_at(p0 - uvec2(1, 0)) : INVALID_VEC4;
    vec4 v = vertex_at(p0);
    for (uint k = 0u; k < PIXELS_PER_INVOCATION; ++k) {
        uvec2 p = p0 + uvec2(k, 0u);
        if (p.x >= pc.width) return;
        uint i = p.y * pc.width + p.x;
        bool right_ok = p.x + 1u < pc.width;
        vec4 right = right_ok ? vertex_at(p + uvec2(1, 0)) : INVALID_VEC4;
        vertex_map[i] = v;
        normal_map[i] = right_ok && p.x > 0u && inner_row
            ? normal_from(v, left, right, vertex_at(p - uvec2(0, 1)), vertex_at(p + uvec2(0, 1))) : INVALID_VEC4;
        left = v;
        v = right;
    }
}
