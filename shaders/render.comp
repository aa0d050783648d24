// render: turns raycast maps of a graphics camera into an RGBA8 image and an OpenGL depth buffer,
// for both maps (raycast.comp and sparse_raycast.comp write the voxel holding each hit).
// Modes: 0 shaded (greyscale Lambertian 0.2 + 0.8 max(0, n.l)), 1 normals ((n + 1) / 2 of the world
// normal), 2 color (colour of the voxel containing the hit, black where that voxel is unobserved).
// Misses are black with depth 1.
// GL depth = far (z - near) / ((far - near) z) for eye depth z (the window depth of the standard
// OpenGL perspective projection with glDepthRange(0, 1)).
// Bindings: 0 vertex (vec4[W*H], world), 1 normal (vec4[W*H], world), 2 depth_m (float[W*H],
//   eye z, 0 = miss), 3 voxel (uint[W*H]: linear / pool index of the hit's voxel, 0xffffffff =
//   none), 4 image (uint[W*H] RGBA8, alpha 255 hit / 0 miss), 5 gl_depth (float[W*H]),
//   6..9 TSDF slabs or pool pages, 10..13 colour slabs or pages (read only).
// Push constants: vec4 eye_near (eye_m xyz, near_m); vec4 light_far (direction towards the
//   light xyz, far_m); uvec4 size_mode (W, H, mode, headlight) (48 bytes). headlight: light from
//   the eye.
// Specialisation constants: 0 slab / page count, 2 slab / page shift (tsdf_voxel.glsl TSDF_SLAB_COUNT,
//   SLAB_SHIFT).
// Local size: 64 x 1 x 1, one invocation per pixel.
// Reference: vkfusion.reference.raycast.shade (the image), vkfusion.reference.raycast.window_depth
//   (the GL depth).
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

#define TSDF_BINDING 6
#define COLOR_BINDING 10
#define TSDF_READONLY
#include "tsdf_voxel.glsl"
#include "maps.glsl"

layout(std430, binding = 0) readonly buffer Vertex { vec4 vertex_w[]; };
layout(std430, binding = 1) readonly buffer Normal { vec4 normal_w[]; };
layout(std430, binding = 2) readonly buffer Depth { float depth_m[]; };
layout(std430, binding = 3) readonly buffer VoxelIndex { uint voxel_index[]; };
layout(std430, binding = 4) writeonly buffer Image { uint image_rgba[]; };
layout(std430, binding = 5) writeonly buffer GlDepth { float window_depth[]; };

layout(push_constant) uniform Push {
    vec4 eye_near;
    vec4 light_far;
    uvec4 size_mode;
} pc;

const uint MODE_SHADED = 0u;
const uint MODE_NORMALS = 1u;

// Colour of voxel `index`, black when it is unobserved or there is none.
vec3 voxel_color(uint index) {
    if (index == 0xffffffffu || (load_voxel(index) >> 16) == 0u) return vec3(0.0);
    return unpackUnorm4x8(load_color(index)).rgb;
}

vec3 shade(vec3 p_w, vec3 n_w, uint index) {
    uint mode = pc.size_mode.z;
    if (mode == MODE_NORMALS) return 0.5 * (n_w + 1.0);
    if (mode != MODE_SHADED) return voxel_color(voxel_index[index]);
    vec3 l = pc.size_mode.w != 0u ? normalize(pc.eye_near.xyz - p_w) : pc.light_far.xyz;
    return vec3(0.2 + 0.8 * max(0.0, dot(n_w, l)));
}

void main() {
    uint index = gl_GlobalInvocationID.x;
    if (index >= pc.size_mode.x * pc.size_mode.y) return;
    float z = depth_m[index];
    vec4 v = vertex_w[index];
    if (!(z > 0.0) || !is_valid(v)) {
        image_rgba[index] = 0u;
        window_depth[index] = 1.0;
        return;
    }
    float near = pc.eye_near.w, far = pc.light_far.w;
    uvec3 q = uvec3(round(clamp(shade(v.xyz, normal_w[index].xyz, index), 0.0, 1.0) * 255.0));
    image_rgba[index] = q.r | (q.g << 8) | (q.b << 16) | (255u << 24);
    window_depth[index] = far * (z - near) / ((far - near) * z);
}
