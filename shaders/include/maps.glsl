// Image-map conventions shared by surface measurement, raycast and ICP.
// Every per-pixel map is a row-major array of width*height entries, index = v * width + u.
//   depth maps:  float, metres along the optical axis, 0 = invalid.
//   vertex maps: vec4 (x, y, z, 1) in metres (camera or world frame, as the stage says),
//                w = 0 (and xyz = 0) = invalid.
//   normal maps: vec4 (nx, ny, nz, 1) unit length, same frame as the vertex map, w = 0 = invalid.
//   colour maps: uint packed RGBA8 (packUnorm4x8 order: r in the low byte).
#ifndef VKF_MAPS_GLSL
#define VKF_MAPS_GLSL

const vec4 INVALID_VEC4 = vec4(0.0);

bool is_valid(vec4 v) { return v.w == 1.0; }

#endif
