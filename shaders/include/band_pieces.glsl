// The frustum pieces a depth image's truncation band covers, shared by the dense brick marking
// (tsdf_brick_mark.comp) and the sparse block allocation (block_request.comp). Include after
// camera.glsl; the including kernel defines `float depth_at(ivec2 px)` (metres, 0 = invalid) and
// `void visit_piece(vec3 lo, vec3 hi)`, which receives
// the world box of one piece in voxel index coordinates of the voxel centres (voxel (i, j, k) has
// its centre at origin_m + (i + 0.5, j + 0.5, k + 0.5) * voxel_m).
//
// A voxel is updated only when its centre projects to a valid pixel (nearest pixel) with
// depth - z_cam >= -truncation, and the bricks or blocks that must be visited are those reaching
// the band |depth - z_cam| <= truncation, i.e. that pixel's frustum piece between
// z = depth - truncation and depth + truncation. One invocation takes a 2 x 2 pixel block. When the
// block's valid depths lie within one truncation of each other, it bounds the union of their
// pieces by the block's frustum piece (block square dilated by PIXEL_MARGIN, z from the smallest
// depth - truncation to the largest + truncation, widened by 0.1 % of the truncation + 1e-6 m);
// otherwise (a depth edge) it bounds each pixel's piece alone. A piece is bounded by the world box
// of its 8 corners. Conservative: every voxel centre of the band lies in some box.
// Reference: vkfusion.reference.tsdf.mark_bricks
#ifndef VKF_BAND_PIECES_GLSL
#define VKF_BAND_PIECES_GLSL

const float PIXEL_MARGIN = 0.51;

float depth_at(ivec2 px);
void visit_piece(vec3 lo, vec3 hi);

struct BandCamera {
    mat4 T_world_cam;
    vec4 intr;
    vec4 grid;  // origin_m xyz, voxel_m
    uvec2 image;
    float truncation_m;
};

// Visits the world box of the frustum piece over pixels [uv_lo, uv_hi] (pixel centres, each
// dilated by PIXEL_MARGIN) and camera z in z.
void visit_frustum_piece(BandCamera cam, vec2 uv_lo, vec2 uv_hi, vec2 z) {
    vec3 lo = vec3(1.0e30), hi = vec3(-1.0e30);
    for (int c = 0; c < 8; ++c) {
        vec2 uv = vec2((c & 1) != 0 ? uv_hi.x + PIXEL_MARGIN : uv_lo.x - PIXEL_MARGIN,
                       (c & 2) != 0 ? uv_hi.y + PIXEL_MARGIN : uv_lo.y - PIXEL_MARGIN);
        vec3 p_w = transform_point(cam.T_world_cam, backproject(cam.intr, uv, z[c >> 2]));
        vec3 g = (p_w - cam.grid.xyz) / cam.grid.w - 0.5;
        lo = min(lo, g);
        hi = max(hi, g);
    }
    visit_piece(lo, hi);
}

// Visits the pieces of the 2 x 2 pixel block with top-left pixel p0 (inside the image; the block
// is clamped to the image).
void visit_band_pieces(BandCamera cam, uvec2 p0) {
    uvec2 p1 = min(p0 + 1u, cam.image - 1u);
    float dz = cam.truncation_m * 1.001 + 1.0e-6;
    float depth[4];
    float d_lo = 1.0e30, d_hi = 0.0;
    for (int k = 0; k < 4; ++k) {
        float d = depth_at(ivec2((k & 1) != 0 ? p1.x : p0.x, (k & 2) != 0 ? p1.y : p0.y));
        depth[k] = d > 0.0 ? d : 0.0;
        if (d > 0.0) {
            d_lo = min(d_lo, d);
            d_hi = max(d_hi, d);
        }
    }
    if (!(d_hi > 0.0)) return;
    if (d_hi - d_lo <= cam.truncation_m) {
        visit_frustum_piece(cam, vec2(p0), vec2(p1), vec2(max(d_lo - dz, 0.0), d_hi + dz));
        return;
    }
    for (int k = 0; k < 4; ++k) {
        vec2 p = vec2((k & 1) != 0 ? p1.x : p0.x, (k & 2) != 0 ? p1.y : p0.y);
        if (depth[k] > 0.0) visit_frustum_piece(cam, p, p, vec2(max(depth[k] - dz, 0.0), depth[k] + dz));
    }
}

#endif
