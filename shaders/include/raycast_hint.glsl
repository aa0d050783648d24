// The depth hint of the surface prediction for tracking, shared by raycast.comp and
// sparse_raycast.comp: right after integrating a depth image from a pose, the model surface seen
// from that pose lies within about one truncation of the measurement, so each pixel searches only
// near its own hint depth, or where it has none (an isolated missing pixel) near the smallest valid
// hint of its 3x3 neighbourhood. (The smallest of the neighbourhood for every pixel put the window
// of a pixel beside a nearer object around that object: the background along every silhouette and
// small step went unpredicted, 12 % of TUM fr3's valid pixels at 160x120.) The including kernel
// defines `float hint_at(ivec2 px)` (metres, 0 = none).
// Reference: vkfusion.reference.raycast.nearest_hint
#ifndef VKF_RAYCAST_HINT_GLSL
#define VKF_RAYCAST_HINT_GLSL

float hint_at(ivec2 px);

// The hint depth of px when valid, else the smallest valid one in its 3x3 neighbourhood, else 0.
float nearest_hint(uvec2 px, uint width, uint height) {
    float best = hint_at(ivec2(px));
    if (best > 0.0) return best;
    for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
            ivec2 q = ivec2(px) + ivec2(dx, dy);
            if (q.x < 0 || q.y < 0 || q.x >= int(width) || q.y >= int(height)) continue;
            float h = hint_at(q);
            if (h > 0.0 && (best == 0.0 || h < best)) best = h;
        }
    }
    return best;
}

#endif
