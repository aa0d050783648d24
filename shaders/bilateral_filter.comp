// bilateral_filter: edge-preserving smoothing of a depth map (KinectFusion eq. 2).
// out(p) = sum_q w(p,q) d(q) / sum_q w(p,q) over valid q (d > 0) in the (2r+1)^2 window inside the
// image, w = exp(-|p-q|^2 * inv_two_sigma_space2 - (d(p)-d(q))^2 * inv_two_sigma_depth2).
// Invalid centres (d = 0) stay 0.
// Bindings: 0 depth_in_m (float[], read), 1 depth_out_m (float[], write); both width*height.
// Push constants: uint width, height; int radius_px; uint pad; float inv_two_sigma_space2 (1/px^2);
//                 float inv_two_sigma_depth2 (1/m^2); float pad[2] (32 bytes).
// Local size: 16 x 8 x 1; one invocation per pixel, out-of-image invocations return.
// Reference: vkfusion.reference.surface_measurement.bilateral_filter
#version 450

layout(local_size_x = 16, local_size_y = 8) in;

layout(std430, binding = 0) readonly buffer DepthIn { float depth_in_m[]; };
layout(std430, binding = 1) writeonly buffer DepthOut { float depth_out_m[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    int radius_px;
    uint pad0;
    float inv_two_sigma_space2;
    float inv_two_sigma_depth2;
    float pad1;
    float pad2;
} pc;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = ivec2(pc.width, pc.height);
    if (p.x >= size.x || p.y >= size.y) return;
    float d0 = depth_in_m[p.y * size.x + p.x];
    if (d0 <= 0.0) {
        depth_out_m[p.y * size.x + p.x] = 0.0;
        return;
    }
    ivec2 lo = max(p - pc.radius_px, ivec2(0));
    ivec2 hi = min(p + pc.radius_px, size - 1);
    float sum_w = 0.0;
    float sum_wd = 0.0;
    for (int y = lo.y; y <= hi.y; ++y) {
        for (int x = lo.x; x <= hi.x; ++x) {
            float d = depth_in_m[y * size.x + x];
            vec2 dp = vec2(x - p.x, y - p.y);
            float dd = d - d0;
            float w = exp(-dot(dp, dp) * pc.inv_two_sigma_space2 - dd * dd * pc.inv_two_sigma_depth2);
            w = d > 0.0 ? w : 0.0;
            sum_w += w;
            sum_wd += w * d;
        }
    }
    depth_out_m[p.y * size.x + p.x] = sum_wd / sum_w;
}
