// Output buffers of a raycast (and of a render) for one image size, allocated once. Layout of
// shaders/include/maps.glsl: row-major, index = v * width + u.
#pragma once

#include <cstdint>
#include <memory>

namespace vkf {

class Buffer;
class Context;

struct RaycastTargets {
    // Throws std::invalid_argument for a zero width or height.
    RaycastTargets(std::shared_ptr<Context> context, uint32_t width, uint32_t height);

    uint32_t width = 0;
    uint32_t height = 0;
    std::shared_ptr<Buffer> vertex_w;  // vec4 world metres, w = 1 hit, all 0 miss
    std::shared_ptr<Buffer> normal_w;  // vec4 unit world normal, w = 1 hit, all 0 miss
    std::shared_ptr<Buffer> depth_m;   // float camera z metres, 0 miss
};

struct RenderTargets {
    RenderTargets(std::shared_ptr<Context> context, uint32_t width, uint32_t height);

    RaycastTargets raycast;
    std::shared_ptr<Buffer> image;     // uint RGBA8 (r in the low byte), row 0 = top, alpha 0 miss
    std::shared_ptr<Buffer> gl_depth;  // float OpenGL window depth in [0, 1], 1 miss
};

}  // namespace vkf
