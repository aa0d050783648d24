// The depth hint of the surface prediction for tracking, shared by raycast.comp and
// sparse_raycast.comp: right after integrating a depth image from a pose, the model surface seen
// from that pose lies within about one truncation of the measurement, so each pixel searches only
// near the smallest valid hint depth in its 3x3 neighbourhood. The including kernel defines
// `float hint_at(ivec2 px)` (metres, 0 = none).
// Reference: vkfusion.reference.raycast.nearest_hint
#ifndef VKF_RAYCAST_HINT_GLSL
#define VKF_RAYCAST_HINT_GLSL

float hint_at(ivec2 px);

// Smallest valid hint depth in the 3x3 neighbourhood of px, 0 when there is none.
float nearest_hint(uvec2 px, uint width, uint height) {
    float best = 0.0;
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
