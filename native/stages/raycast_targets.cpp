#include "raycast_targets.hpp"

#include <stdexcept>

#include "buffer.hpp"

namespace vkf {
namespace {

std::shared_ptr<Buffer> map_buffer(const std::shared_ptr<Context>& context, uint32_t width, uint32_t height,
                                   uint32_t bytes_per_pixel, const char* label) {
    if (width == 0 || height == 0) throw std::invalid_argument("image width and height must be >= 1 pixel");
    return std::make_shared<Buffer>(context, uint64_t(width) * height * bytes_per_pixel, MemoryKind::Device, label);
}

}  // namespace

RaycastTargets::RaycastTargets(std::shared_ptr<Context> context, uint32_t w, uint32_t h)
    : width(w),
      height(h),
      vertex_w(map_buffer(context, w, h, 16, "raycast vertex_w")),
      normal_w(map_buffer(context, w, h, 16, "raycast normal_w")),
      depth_m(map_buffer(context, w, h, 4, "raycast depth_m")) {}

RenderTargets::RenderTargets(std::shared_ptr<Context> context, uint32_t w, uint32_t h)
    : raycast(context, w, h),
      image(map_buffer(context, w, h, 4, "render image")),
      gl_depth(map_buffer(context, w, h, 4, "render gl_depth")) {}

}  // namespace vkf
