// Pinhole camera helpers shared by all stages (vision convention: x right, y down, z forward).
// intr = (fx, fy, cx, cy) in pixels; pixel (u, v) has its centre at integer coordinates.
#ifndef VKF_CAMERA_GLSL
#define VKF_CAMERA_GLSL

vec3 backproject(vec4 intr, vec2 pixel, float depth_m) {
    return vec3((pixel.x - intr.z) * depth_m / intr.x, (pixel.y - intr.w) * depth_m / intr.y, depth_m);
}

// Pixel coordinates of a camera-frame point with z > 0.
vec2 project(vec4 intr, vec3 p_cam) {
    return vec2(intr.x * p_cam.x / p_cam.z + intr.z, intr.y * p_cam.y / p_cam.z + intr.w);
}

// Rigid transforms are passed as mat4 (column-major, GLSL convention): p' = (T * vec4(p, 1)).xyz.
vec3 transform_point(mat4 T, vec3 p) { return (T * vec4(p, 1.0)).xyz; }
vec3 rotate_vector(mat4 T, vec3 v) { return mat3(T) * v; }

#endif
