// marching_cubes_vertices: writes one vertex per kept voxel edge: position in metres (linear
// crossing of the TSDF zero between the two voxel centres), unit normal (TSDF gradient by
// central differences over observed neighbours, linear along the edge; points to positive TSDF)
// and, with colour, RGBA8 interpolated the same way.
// Bindings: 0-3 TSDF slabs (read), 4-7 colour slabs (read; TSDF slabs stand in without colour),
//           8 flags (uvec4[words], read), 9 counts (uvec2[words]: scanned first indices, read),
//           10 positions (float[3 V], written), 11 normals (float[3 V], written),
//           12 colours (uint[V], written when has_color).
// Push constants: marching_cubes.glsl Push (48 bytes).
// Local size: 256; one invocation per word, looping over its kept edges.
// Reference: vkfusion.reference.marching_cubes.marching_cubes (its step
//   vkfusion.reference.marching_cubes._vertices)
#version 450
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 256) in;

#define TSDF_BINDING 0
#define COLOR_BINDING 4
#define TSDF_READONLY
#include "tsdf_voxel.glsl"
#include "marching_cubes.glsl"

layout(std430, binding = 8) readonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 9) readonly buffer Counts { uvec2 counts[]; };
layout(std430, binding = 10) writeonly buffer Positions { float positions[]; };
layout(std430, binding = 11) writeonly buffer Normals { float normals[]; };
layout(std430, binding = 12) writeonly buffer Colors { uint colors[]; };

float tsdf_at(uvec3 p) { return voxel_tsdf(load_voxel(voxel_index(p))); }

// One gradient component: central difference over observed neighbours, one-sided at a gap.
float gradient_axis(uvec3 p, uint axis, float centre) {
    uvec3 step = uvec3(axis == 0u, axis == 1u, axis == 2u);
    float plus = centre, minus = centre, dist = 0.0;
    if (p[axis] + 1u < pc.res[axis]) {
        uint v = load_voxel(voxel_index(p + step));
        if (voxel_observed(v)) { plus = voxel_tsdf(v); dist += 1.0; }
    }
    if (p[axis] > 0u) {
        uint v = load_voxel(voxel_index(p - step));
        if (voxel_observed(v)) { minus = voxel_tsdf(v); dist += 1.0; }
    }
    return dist > 0.0 ? (plus - minus) / dist : 0.0;
}

vec3 gradient(uvec3 p, float centre) {
    return vec3(gradient_axis(p, 0u, centre), gradient_axis(p, 1u, centre), gradient_axis(p, 2u, centre));
}

vec3 rgb_at(uvec3 p) {
    uint c = load_color(voxel_index(p));
    return vec3(float(c & 0xffu), float((c >> 8) & 0xffu), float((c >> 16) & 0xffu));
}

uint pack_rgb(vec3 c) {
    uvec3 q = uvec3(floor(c + 0.5));
    return q.r | (q.g << 8) | (q.b << 16) | 0xff000000u;
}

void emit_vertex(uint index, uvec3 a, uint axis) {
    uvec3 step = uvec3(axis == 0u, axis == 1u, axis == 2u);
    uvec3 b = a + step;
    float fa = tsdf_at(a), fb = tsdf_at(b);
    float t = fa / (fa - fb);
    vec3 p = pc.origin_size.xyz + (vec3(a) + 0.5 + t * vec3(step)) * pc.origin_size.w;
    vec3 g = gradient(a, fa) * (1.0 - t) + gradient(b, fb) * t;
    float len = length(g);
    vec3 n = len > 0.0 ? g / len : vec3(step) * sign(fb - fa);
    for (uint c = 0u; c < 3u; ++c) {
        positions[3u * index + c] = p[c];
        normals[3u * index + c] = n[c];
    }
    if (pc.has_color != 0u) colors[index] = pack_rgb(rgb_at(a) * (1.0 - t) + rgb_at(b) * t);
}

void main() {
    uint w = word_id();
    if (w >= pc.word_count) return;
    uvec4 f = flags[w];
    if ((f.y | f.z | f.w) == 0u) return;
    uvec3 base = word_origin(w);
    uint index = counts[w].x;
    for (uint axis = 0u; axis < 3u; ++axis) {
        uint bits = f[axis + 1u];
        while (bits != 0u) {
            uint l = uint(findLSB(bits));
            bits &= bits - 1u;
            emit_vertex(index++, base + uvec3(l, 0u, 0u), axis);
        }
    }
}
