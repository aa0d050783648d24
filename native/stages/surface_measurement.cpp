#include "surface_measurement.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "buffer.hpp"
#include "command_stream.hpp"
#include "context.hpp"
#include "kernel.hpp"

namespace vkf {
namespace {

struct ConvertPush {
    float inv_scale;
    float depth_min_m;
    float depth_max_m;
    uint32_t count;
};
static_assert(sizeof(ConvertPush) == 16);

struct BilateralPush {
    uint32_t width, height;
    uint32_t pad0, pad1;
    float inv_two_sigma_space2;
    float inv_two_sigma_depth2;
    float pad2, pad3;
};
static_assert(sizeof(BilateralPush) == 32);

struct PyramidPush {
    uint32_t fine_w, fine_h, coarse_w, coarse_h;
    float max_diff_m;
    float pad0, pad1, pad2;
};
static_assert(sizeof(PyramidPush) == 32);

struct VertexNormalPush {
    float intr[4];
    uint32_t width, height;
    uint32_t pad0, pad1;
};
static_assert(sizeof(VertexNormalPush) == 32);

constexpr uint32_t kMaxRadiusPx = 15;
constexpr uint32_t kBilateralPixelsPerInvocation = 8;  // PIXELS_PER_INVOCATION in bilateral_filter.comp
constexpr uint32_t kVertexNormalPixelsPerInvocation = 4;  // PIXELS_PER_INVOCATION in vertex_normal_maps.comp
constexpr uint32_t kConvertPixelsPerInvocation = 4;  // pixels per invocation of depth_convert.comp

void check_params(uint32_t width, uint32_t height, uint32_t levels, const BilateralParams& p) {
    if (width == 0 || height == 0) throw std::invalid_argument("SurfaceMeasurement: width and height must be > 0");
    if (levels < 1) throw std::invalid_argument("SurfaceMeasurement: levels must be >= 1");
    if (levels > 31 || (width >> (levels - 1)) == 0 || (height >> (levels - 1)) == 0)
        throw std::invalid_argument("SurfaceMeasurement: levels=" + std::to_string(levels) + " is too many for " +
                                    std::to_string(width) + "x" + std::to_string(height));
    if (!(p.sigma_space_px > 0.0f) || !std::isfinite(p.sigma_space_px))
        throw std::invalid_argument("SurfaceMeasurement: sigma_space_px must be finite and > 0");
    if (!(p.sigma_depth_m > 0.0f) || !std::isfinite(p.sigma_depth_m))
        throw std::invalid_argument("SurfaceMeasurement: sigma_depth_m must be finite and > 0");
    if (p.radius_px > kMaxRadiusPx)
        throw std::invalid_argument("SurfaceMeasurement: radius_px must be <= " + std::to_string(kMaxRadiusPx));
}

std::shared_ptr<Buffer> make_buffer(const std::shared_ptr<Context>& ctx, uint64_t bytes, MemoryKind kind,
                                    const std::string& label) {
    return std::make_shared<Buffer>(ctx, bytes, kind, label);
}

}  // namespace

SurfaceMeasurement::SurfaceMeasurement(std::shared_ptr<Context> context, uint32_t width, uint32_t height,
                                       uint32_t levels, BilateralParams params, uint32_t filter_level)
    : context_(std::move(context)), params_(params), filter_level_(filter_level) {
    check_params(width, height, levels, params);
    if (filter_level >= levels)
        throw std::invalid_argument("SurfaceMeasurement: filter_level=" + std::to_string(filter_level) +
                                    " must be < levels=" + std::to_string(levels));
    convert_ = load_kernel(context_, "depth_convert", sizeof(ConvertPush));
    bilateral_ = load_kernel(context_, "bilateral_filter", sizeof(BilateralPush), {filter_radius_px()});
    pyramid_ = load_kernel(context_, "depth_pyramid", sizeof(PyramidPush));
    vertex_normal_ = load_kernel(context_, "vertex_normal_maps", sizeof(VertexNormalPush));
    uint64_t pixels = uint64_t(width) * height;
    raw_depth_m_ = make_buffer(context_, pixels * sizeof(float), MemoryKind::Upload, "raw_depth_m");
    raw_u16_ = make_buffer(context_, (pixels + 1) / 2 * sizeof(uint32_t), MemoryKind::Upload, "raw_depth_u16");
    for (uint32_t l = 0; l < levels; ++l) {
        uint32_t w = width >> l, h = height >> l;
        uint64_t n = uint64_t(w) * h;
        std::string suffix = "[" + std::to_string(l) + "]";
        sizes_.emplace_back(w, h);
        if (l == 0 && filter_level > 0)
            depth_.push_back(raw_depth_m_);
        else
            depth_.push_back(make_buffer(context_, n * sizeof(float), MemoryKind::Device, "depth_m" + suffix));
        if (l == filter_level && l > 0)
            unfiltered_ = make_buffer(context_, n * sizeof(float), MemoryKind::Device, "unfiltered_depth_m" + suffix);
        vertex_.push_back(make_buffer(context_, n * 4 * sizeof(float), MemoryKind::Device, "vertex_map" + suffix));
        normal_.push_back(make_buffer(context_, n * 4 * sizeof(float), MemoryKind::Device, "normal_map" + suffix));
    }
}

void SurfaceMeasurement::upload_depth_m(const float* depth_m) {
    raw_depth_m_->upload(depth_m, uint64_t(sizes_[0].first) * sizes_[0].second * sizeof(float));
    convert_params_.pending = false;
}

void SurfaceMeasurement::upload_depth_raw(const uint16_t* raw, float depth_scale, float depth_min_m,
                                          float depth_max_m) {
    if (!(depth_scale > 0.0f) || !std::isfinite(depth_scale))
        throw std::invalid_argument("SurfaceMeasurement: depth_scale must be finite and > 0");
    if (!(depth_min_m >= 0.0f) || !(depth_max_m >= depth_min_m) || !std::isfinite(depth_max_m))
        throw std::invalid_argument("SurfaceMeasurement: need finite 0 <= depth_min_m <= depth_max_m");
    raw_u16_->upload(raw, uint64_t(sizes_[0].first) * sizes_[0].second * sizeof(uint16_t));
    convert_params_ = {true, 1.0f / depth_scale, depth_min_m, depth_max_m};
}

void SurfaceMeasurement::record(CommandStream& stream, const std::array<float, 4>& intrinsics_level0,
                                uint32_t map_levels) const {
    stream.begin_stage("surface_measurement");
    if (convert_params_.pending) {
        record_convert(stream);
        stream.barrier();
    }
    for (uint32_t l = 1; l <= filter_level_; ++l) {
        record_pyramid_step(stream, *depth_[l - 1], l, l == filter_level_ ? *unfiltered_ : *depth_[l]);
        stream.barrier();
    }
    record_bilateral(stream);
    for (uint32_t l = 0; l < levels(); ++l) {
        stream.barrier();
        if (l + 1 < levels() && l + 1 > filter_level_) record_pyramid_step(stream, *depth_[l], l + 1, *depth_[l + 1]);
        double s = double(1u << l);
        std::array<float, 4> intr{float(intrinsics_level0[0] / s), float(intrinsics_level0[1] / s),
                                  float((intrinsics_level0[2] + 0.5) / s - 0.5),
                                  float((intrinsics_level0[3] + 0.5) / s - 0.5)};
        if (map_levels & (1u << l)) record_vertex_normal(stream, l, intr);
    }
    stream.end_stage();
}

void SurfaceMeasurement::record_convert(CommandStream& stream) const {
    uint32_t count = sizes_[0].first * sizes_[0].second;
    ConvertPush push{convert_params_.inv_scale, convert_params_.depth_min_m, convert_params_.depth_max_m, count};
    stream.dispatch_threads(*convert_, {raw_u16_.get(), raw_depth_m_.get()}, &push, sizeof(push),
                            (count + kConvertPixelsPerInvocation - 1) / kConvertPixelsPerInvocation);
}

void SurfaceMeasurement::record_bilateral(CommandStream& stream) const {
    uint32_t l = filter_level_;
    float ss = params_.sigma_space_px / float(1u << l), sd = params_.sigma_depth_m;
    BilateralPush push{sizes_[l].first, sizes_[l].second, 0, 0,
                       1.0f / (2.0f * ss * ss), 1.0f / (2.0f * sd * sd), 0.0f, 0.0f};
    uint32_t threads_x = (sizes_[l].first + kBilateralPixelsPerInvocation - 1) / kBilateralPixelsPerInvocation;
    const Buffer* in = l == 0 ? raw_depth_m_.get() : unfiltered_.get();
    stream.dispatch_threads(*bilateral_, {in, depth_[l].get()}, &push, sizeof(push), threads_x, sizes_[l].second);
}

void SurfaceMeasurement::record_pyramid_step(CommandStream& stream, const Buffer& fine_m, uint32_t coarse_level,
                                             const Buffer& coarse_m) const {
    const auto& fine = sizes_[coarse_level - 1];
    const auto& coarse = sizes_[coarse_level];
    PyramidPush push{fine.first, fine.second, coarse.first, coarse.second, 3.0f * params_.sigma_depth_m,
                     0.0f, 0.0f, 0.0f};
    stream.dispatch_threads(*pyramid_, {&fine_m, &coarse_m}, &push, sizeof(push), coarse.first, coarse.second);
}

void SurfaceMeasurement::record_vertex_normal(CommandStream& stream, uint32_t level,
                                              const std::array<float, 4>& intr) const {
    VertexNormalPush push{{intr[0], intr[1], intr[2], intr[3]}, sizes_[level].first, sizes_[level].second, 0, 0};
    uint32_t threads_x = (sizes_[level].first + kVertexNormalPixelsPerInvocation - 1) / kVertexNormalPixelsPerInvocation;
    stream.dispatch_threads(*vertex_normal_, {depth_[level].get(), vertex_[level].get(), normal_[level].get()},
                            &push, sizeof(push), threads_x, sizes_[level].second);
}

void SurfaceMeasurement::check_level(uint32_t level) const {
    if (level >= levels())
        throw std::invalid_argument("SurfaceMeasurement: level " + std::to_string(level) + " out of range (levels=" +
                                    std::to_string(levels()) + ")");
}

std::pair<uint32_t, uint32_t> SurfaceMeasurement::level_size(uint32_t level) const {
    check_level(level);
    return sizes_[level];
}

std::shared_ptr<Buffer> SurfaceMeasurement::depth(uint32_t level) const {
    check_level(level);
    return depth_[level];
}

std::shared_ptr<Buffer> SurfaceMeasurement::vertex_map(uint32_t level) const {
    check_level(level);
    return vertex_[level];
}

std::shared_ptr<Buffer> SurfaceMeasurement::normal_map(uint32_t level) const {
    check_level(level);
    return normal_[level];
}

}  // namespace vkf
