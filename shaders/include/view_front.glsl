// Which stored blocks / bricks a frame's free space reaches, written once for the sparse map's
// block_list and the dense map's tsdf_brick_compact. Include after camera.glsl; the including
// kernel defines `float depth_at(ivec2 px)` (metres, 0 = invalid) for its depth image.
//
// Rule: a box with centre c_c (camera frame) and radius r (its half diagonal) is in front of the
// measured surface when c_c.z > 0, its centre's nearest pixel p lies within h = floor(fx r / c_c.z)
// pixels of the image (the box may reach into it), and the largest valid depth d among p clamped
// to the image and the four pixels h / 2 (rounded down) from it along x and y (clamped) satisfies
// c_c.z - r < d. Such a box may hold voxels the frame sees as free space, so the integration
// visits it (tsdf_update.glsl decides per voxel); boxes entirely behind the surface, outside the
// view or without depth are left alone.
// Reference: vkfusion.reference.tsdf.view_front
#ifndef VKF_VIEW_FRONT_GLSL
#define VKF_VIEW_FRONT_GLSL

float depth_at(ivec2 px);

bool view_front(vec3 c_c, float radius_m, vec4 intr, ivec2 image) {
    if (!(c_c.z > 0.0)) return false;
    ivec2 px = ivec2(floor(project(intr, c_c) + 0.5));
    int h = int(floor(min(intr.x * radius_m / c_c.z, 65536.0)));
    if (any(lessThan(px, ivec2(-h))) || any(greaterThanEqual(px, image + h))) return false;
    ivec2 hi = image - 1;
    px = clamp(px, ivec2(0), hi);
    h /= 2;
    float d = depth_at(px);
    d = max(d, depth_at(ivec2(min(px.x + h, hi.x), px.y)));
    d = max(d, depth_at(ivec2(max(px.x - h, 0), px.y)));
    d = max(d, depth_at(ivec2(px.x, min(px.y + h, hi.y))));
    d = max(d, depth_at(ivec2(px.x, max(px.y - h, 0))));
    return d > 0.0 && c_c.z - radius_m < d;
}

// view_front for the cube of side side_m whose lowest world corner is lo_m.
bool cube_view_front(mat4 T_cam_world, vec3 lo_m, float side_m, vec4 intr, ivec2 image) {
    vec3 c_c = transform_point(T_cam_world, lo_m + 0.5 * side_m);
    return view_front(c_c, 0.5 * sqrt(3.0) * side_m, intr, image);
}

#endif
