#include "surface_prediction.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "buffer.hpp"
#include "command_stream.hpp"
#include "kernel.hpp"

namespace vkf {
namespace {

struct RenderPush {
    float eye_near[4];
    float light_far[4];
    uint32_t size_mode[4];
};
static_assert(sizeof(RenderPush) == 48);

constexpr uint64_t kMaxPixels = uint64_t(65535) * 64;

using Vec3 = std::array<float, 3>;

std::shared_ptr<Buffer> map_buffer(const std::shared_ptr<Context>& context, uint32_t width, uint32_t height,
                                   uint32_t bytes_per_pixel, const char* label) {
    if (width == 0 || height == 0) throw std::invalid_argument("image width and height must be >= 1 pixel");
    return std::make_shared<Buffer>(context, uint64_t(width) * height * bytes_per_pixel, MemoryKind::Device, label);
}

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 normalized(const Vec3& a, const char* what) {
    float n = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    if (!(n > 1e-12f) || !std::isfinite(n)) throw std::invalid_argument(what);
    return {a[0] / n, a[1] / n, a[2] / n};
}

}  // namespace

RaycastTargets::RaycastTargets(std::shared_ptr<Context> context, uint32_t w, uint32_t h)
    : width(w),
      height(h),
      vertex_w(map_buffer(context, w, h, 16, "raycast vertex_w")),
      normal_w(map_buffer(context, w, h, 16, "raycast normal_w")),
      depth_m(map_buffer(context, w, h, 4, "raycast depth_m")),
      voxel(map_buffer(context, w, h, 4, "raycast voxel")) {}

RenderTargets::RenderTargets(std::shared_ptr<Context> context, uint32_t w, uint32_t h)
    : raycast(context, w, h),
      image(map_buffer(context, w, h, 4, "render image")),
      gl_depth(map_buffer(context, w, h, 4, "render gl_depth")) {}

void check_image(uint32_t width, uint32_t height) {
    if (width == 0 || height == 0 || uint64_t(width) * height > kMaxPixels)
        throw std::invalid_argument("image must have 1 to " + std::to_string(kMaxPixels) + " pixels, got " +
                                    std::to_string(width) + " x " + std::to_string(height));
}

void check_raycast_image(uint32_t width, uint32_t height) {
    check_image(width, height);
    if (width > 0xffff || height > 0xffff)
        throw std::invalid_argument("raycast images are limited to 65535 pixels per side");
}

void check_size(const Buffer& b, uint64_t bytes, const char* what) {
    if (b.size() < bytes)
        throw std::invalid_argument(std::string(what) + " buffer holds " + std::to_string(b.size()) +
                                    " bytes, the image needs " + std::to_string(bytes));
}

void to_column_major(const std::array<float, 16>& row_major, float* out) {
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) out[c * 4 + r] = row_major[r * 4 + c];
}

std::array<float, 16> rigid_inverse(const std::array<float, 16>& T) {
    std::array<float, 16> out{};
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) out[r * 4 + c] = T[c * 4 + r];
        out[r * 4 + 3] = -(T[0 * 4 + r] * T[3] + T[1 * 4 + r] * T[7] + T[2 * 4 + r] * T[11]);
    }
    out[15] = 1.0f;
    return out;
}

Pinhole look_at_pinhole(const LookAtCamera& cam, uint32_t width, uint32_t height) {
    check_image(width, height);
    if (!(cam.fov_y_deg > 0.0f && cam.fov_y_deg < 180.0f))
        throw std::invalid_argument("fov_y_deg must be in (0, 180)");
    if (!(cam.near_m > 0.0f && cam.far_m > cam.near_m && std::isfinite(cam.far_m)))
        throw std::invalid_argument("need 0 < near_m < far_m < inf");
    Vec3 f = normalized(sub(cam.target_m, cam.eye_m), "target_m must differ from eye_m");
    Vec3 r = normalized(cross(f, cam.up), "up must not be parallel to the viewing direction");
    Vec3 u = cross(r, f);
    float focal = 0.5f * float(height) / std::tan(0.5f * cam.fov_y_deg * float(M_PI) / 180.0f);
    Pinhole p{{focal, focal, 0.5f * float(width) - 0.5f, 0.5f * float(height) - 0.5f}, {}};
    for (int a = 0; a < 3; ++a) {
        p.T_world_cam[a * 4 + 0] = r[a];
        p.T_world_cam[a * 4 + 1] = -u[a];
        p.T_world_cam[a * 4 + 2] = f[a];
        p.T_world_cam[a * 4 + 3] = cam.eye_m[a];
    }
    p.T_world_cam[15] = 1.0f;
    return p;
}

Shading::Shading(std::shared_ptr<Context> context, uint32_t slab_count, uint32_t slab_shift)
    : render_(load_kernel(std::move(context), "render", sizeof(RenderPush), {slab_count, 0, slab_shift})) {}

Shading::~Shading() = default;

void Shading::record(CommandStream& stream, RenderTargets& targets, const LookAtCamera& camera, RenderMode mode,
                     const std::array<float, 3>& light_dir, bool headlight, const std::vector<const Buffer*>& tsdf,
                     const std::vector<const Buffer*>& color) const {
    const RaycastTargets& rc = targets.raycast;
    RenderPush p{};
    for (int a = 0; a < 3; ++a) {
        p.eye_near[a] = camera.eye_m[a];
        p.light_far[a] = light_dir[a];
    }
    p.eye_near[3] = camera.near_m;
    p.light_far[3] = camera.far_m;
    p.size_mode[0] = rc.width;
    p.size_mode[1] = rc.height;
    p.size_mode[2] = static_cast<uint32_t>(mode);
    p.size_mode[3] = headlight ? 1 : 0;
    std::vector<const Buffer*> buffers{rc.vertex_w.get(), rc.normal_w.get(), rc.depth_m.get(), rc.voxel.get(),
                                       targets.image.get(), targets.gl_depth.get()};
    buffers.insert(buffers.end(), tsdf.begin(), tsdf.end());
    buffers.insert(buffers.end(), color.begin(), color.end());
    stream.begin_stage("render");
    stream.barrier();
    stream.dispatch_threads(*render_, buffers, &p, sizeof(p), rc.width * rc.height);
    stream.end_stage();
}

}  // namespace vkf
