// render: turns raycast maps of a graphics camera into an RGBA8 image and an OpenGL depth buffer.
// Modes: 0 shaded (greyscale Lambertian 0.2 + 0.8 max(0, n.l)), 1 normals ((n + 1) / 2 of the world
// normal), 2 color (colour of the voxel containing the hit). Misses are black with depth 1.
// GL depth = far (z - near) / ((far - near) z) for eye depth z (the window depth of the standard
// OpenGL perspective projection with glDepthRange(0, 1)).
// Bindings: 0 vertex (vec4[W*H], world), 1 normal (vec4[W*H], world), 2 depth_m (float[W*H],
//   eye z, 0 = miss), 3 image (uint[W*H] RGBA8, alpha 255 hit / 0 miss), 4 gl_depth (float[W*H]),
//   5..8 TSDF slabs, 9..12 colour slabs (read only).
// Push constants: vec4 eye_near (eye_m xyz, near_m); vec4 light_far (direction towards the
//   light xyz, far_m); vec4 grid (origin_m xyz, voxel_m); uvec4 res_width (X, Y, Z, W);
//   uvec4 height_mode (H, mode, headlight, 0) (80 bytes). headlight: light from the eye.
// Local size: 64 x 1 x 1, one invocation per pixel.
// Reference: vkfusion.reference.raycast.render
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

#define TSDF_BINDING 5
#define COLOR_BINDING 9
#define TSDF_READONLY
#include "tsdf_voxel.glsl"
#include "maps.glsl"

layout(std430, binding = 0) readonly buffer Vertex { vec4 vertex_w[]; };
layout(std430, binding = 1) readonly buffer Normal { vec4 normal_w[]; };
layout(std430, binding = 2) readonly buffer Depth { float depth_m[]; };
layout(std430, binding = 3) writeonly buffer Image { uint image_rgba[]; };
layout(std430, binding = 4) writeonly buffer GlDepth { float window_depth[]; };

layout(push_constant) uniform Push {
    vec4 eye_near;
    vec4 light_far;
    vec4 grid;
    uvec4 res_width;
    uvec4 height_mode;
} pc;

const uint MODE_SHADED = 0u;
const uint MODE_NORMALS = 1u;

// Colour of the voxel containing p_w, black when that voxel is unobserved.
vec3 voxel_color(vec3 p_w) {
    uvec3 res = pc.res_width.xyz;
    uvec3 i = uvec3(clamp(ivec3(floor((p_w - pc.grid.xyz) / pc.grid.w)), ivec3(0), ivec3(res) - 1));
    uint index = i.x + res.x * (i.y + res.y * i.z);
    if ((load_voxel(index) >> 16) == 0u) return vec3(0.0);
    return unpackUnorm4x8(load_color(index)).rgb;
}

vec3 shade(vec3 p_w, vec3 n_w) {
    uint mode = pc.height_mode.y;
    if (mode == MODE_NORMALS) return 0.5 * (n_w + 1.0);
    if (mode != MODE_SHADED) return voxel_color(p_w);
    vec3 l = pc.height_mode.z != 0u ? normalize(pc.eye_near.xyz - p_w) : pc.light_far.xyz;
    return vec3(0.2 + 0.8 * max(0.0, dot(n_w, l)));
}

void main() {
    uint index = gl_GlobalInvocationID.x;
    if (index >= pc.res_width.w * pc.height_mode.x) return;
    float z = depth_m[index];
    vec4 v = vertex_w[index];
    if (!(z > 0.0) || !is_valid(v)) {
        image_rgba[index] = 0u;
        window_depth[index] = 1.0;
        return;
    }
    float near = pc.eye_near.w, far = pc.light_far.w;
    uvec3 q = uvec3(round(clamp(shade(v.xyz, normal_w[index].xyz), 0.0, 1.0) * 255.0));
    image_rgba[index] = q.r | (q.g << 8) | (q.b << 16) | (255u << 24);
    window_depth[index] = far * (z - near) / ((far - near) * z);
}
