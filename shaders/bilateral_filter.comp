// bilateral_filter: edge-preserving smoothing of a depth map (KinectFusion eq. 2).
// out(p) = sum_q w(p,q) d(q) / sum_q w(p,q) over valid q (d > 0) in the (2r+1)^2 window inside the
// image, w = exp(-|p-q|^2 * inv_two_sigma_space2 - (d(p)-d(q))^2 * inv_two_sigma_depth2).
// Invalid centres (d = 0) stay 0. exp is evaluated by exp2_neg (polynomial, relative error
// < 3e-7 in float32 above 2^-126), which is far cheaper on lavapipe than the built-in.
// Bindings: 0 depth_in_m (float[], read), 1 depth_out_m (float[], write); both width*height.
// Push constants: uint width, height; uint pad[2]; float inv_two_sigma_space2 (1/px^2);
//                 float inv_two_sigma_depth2 (1/m^2); float pad[2] (32 bytes).
// Specialisation: constant_id 0 RADIUS_PX (r), so that the window loops unroll.
// Local size: 16 x 8 x 1; each invocation filters PIXELS_PER_INVOCATION (8) horizontally adjacent
// pixels from one register row of 8 + 2r loads per window row (dispatch ceil(width/8) x height);
// outside pixels are skipped.
// Reference: vkfusion.reference.surface_measurement.bilateral_filter
#version 450

layout(local_size_x = 16, local_size_y = 8) in;
layout(constant_id = 0) const int RADIUS_PX = 3;

layout(std430, binding = 0) readonly buffer DepthIn { float depth_in_m[]; };
layout(std430, binding = 1) writeonly buffer DepthOut { float depth_out_m[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    uint pad0;
    uint pad1;
    float inv_two_sigma_space2;
    float inv_two_sigma_depth2;
    float pad2;
    float pad3;
} pc;

const int PIXELS_PER_INVOCATION = 8;
const float LOG2E = 1.4426950408889634;

// 2^x for x <= 0: 2^round(x) from the exponent bits times a degree-6 fit of 2^f on [-0.5, 0.5].
float exp2_neg(float x) {
    x = max(x, -126.0);
    float i = floor(x + 0.5);
    float f = x - i;
    float p = 1.546531857457012e-4;
    p = p * f + 1.3395285932347178e-3;
    p = p * f + 9.618040174245834e-3;
    p = p * f + 5.550340563058853e-2;
    p = p * f + 2.4022650718688965e-1;
    p = p * f + 6.931471824645996e-1;
    p = p * f + 1.0;
    return p * intBitsToFloat((int(i) + 127) << 23);
}

// Depth at (x, row / width), 0 outside the image.
float depth_at(int row, bool row_ok, int x) {
    float d = depth_in_m[row + clamp(x, 0, int(pc.width) - 1)];
    return (row_ok && x >= 0 && x < int(pc.width)) ? d : 0.0;
}

void main() {
    const int K = PIXELS_PER_INVOCATION;
    const int R = RADIUS_PX;
    ivec2 size = ivec2(pc.width, pc.height);
    ivec2 p0 = ivec2(gl_GlobalInvocationID.x * K, gl_GlobalInvocationID.y);
    if (p0.x >= size.x || p0.y >= size.y) return;
    float ks = -pc.inv_two_sigma_space2 * LOG2E;
    float kd = -pc.inv_two_sigma_depth2 * LOG2E;
    float d0[K], sum_w[K], sum_wd[K];
    for (int k = 0; k < K; ++k) {
        d0[k] = depth_at(p0.y * size.x, true, p0.x + k);
        sum_w[k] = 0.0;
        sum_wd[k] = 0.0;
    }
    for (int dy = -R; dy <= R; ++dy) {
        int y = p0.y + dy;
        int row = clamp(y, 0, size.y - 1) * size.x;
        bool row_ok = y >= 0 && y < size.y;
        float window_row[K + 2 * R];
        for (int j = 0; j < K + 2 * R; ++j) window_row[j] = depth_at(row, row_ok, p0.x - R + j);
        for (int k = 0; k < K; ++k) {
            for (int dx = -R; dx <= R; ++dx) {
                float d = window_row[k + R + dx];
                float dd = d - d0[k];
                float w = exp2_neg(float(dy * dy + dx * dx) * ks + dd * dd * kd);
                w = d > 0.0 ? w : 0.0;
                sum_w[k] += w;
                sum_wd[k] += w * d;
            }
        }
    }
    for (int k = 0; k < K; ++k) {
        if (p0.x + k < size.x) depth_out_m[p0.y * size.x + p0.x + k] = d0[k] > 0.0 ? sum_wd[k] / sum_w[k] : 0.0;
    }
}
