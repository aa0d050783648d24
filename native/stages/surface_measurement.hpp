// Surface measurement (KinectFusion §3.2): raw depth -> bilateral filter -> depth pyramid ->
// per-level camera-frame vertex and normal maps, all kept on the GPU for tracking. The filter runs
// at pyramid level filter_level (0 = the paper): the levels below it are the unfiltered pyramid of
// the raw depth, so a pipeline that reads nothing finer than level 1 filters a quarter of the pixels.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

namespace vkf {

class Buffer;
class CommandStream;
class Context;
class Kernel;

// Values come from the caller (vkfusion.FusionConfig holds the defaults).
struct BilateralParams {
    float sigma_space_px;  // spatial Gaussian sigma, pixels
    float sigma_depth_m;   // range Gaussian sigma, metres (the pyramid rejects > 3 sigma)
    uint32_t radius_px;    // window half-size: (2r+1)^2 pixels
};

class SurfaceMeasurement {
public:
    // Allocates every buffer. Throws std::invalid_argument for zero sizes, levels < 1, a level
    // smaller than 1x1 (sizes halve with floor division), non-positive sigmas, radius > 15 or
    // filter_level >= levels. params (sigma_space_px, radius_px) are in level-0 pixels: the filter
    // at filter_level uses sigma_space_px / 2^filter_level and filter_radius_px().
    SurfaceMeasurement(std::shared_ptr<Context> context, uint32_t width, uint32_t height, uint32_t levels,
                       BilateralParams params, uint32_t filter_level = 0);

    // width*height metres, row-major, 0 = invalid. Written to raw_depth_m() now; the caller must
    // not have a submission in flight that reads it.
    void upload_depth_m(const float* depth_m);
    // width*height raw units; record() then converts them on the GPU into raw_depth_m():
    // raw / depth_scale metres, 0 outside [depth_min_m, depth_max_m] or where raw == 0.
    void upload_depth_raw(const uint16_t* raw, float depth_scale, float depth_min_m, float depth_max_m);

    // Records (convert if the last upload was raw) -> unfiltered pyramid down to filter_level ->
    // bilateral -> pyramid -> vertex/normal maps, with barriers, as timed stage
    // "surface_measurement". intrinsics_level0 = fx, fy, cx, cy.
    // map_levels: bit l set = compute level l's vertex and normal maps (the others keep what they
    // held); every level's filtered depth is always computed.
    void record(CommandStream& stream, const std::array<float, 4>& intrinsics_level0,
                uint32_t map_levels = ~0u) const;

    uint32_t levels() const { return static_cast<uint32_t>(sizes_.size()); }
    uint32_t filter_level() const { return filter_level_; }
    // The window radius at filter_level: radius_px scaled like the pixels, ceil(radius_px / 2^level).
    uint32_t filter_radius_px() const { return (params_.radius_px + (1u << filter_level_) - 1) >> filter_level_; }
    std::pair<uint32_t, uint32_t> level_size(uint32_t level) const;  // (width, height)
    std::shared_ptr<Buffer> raw_depth_m() const { return raw_depth_m_; }
    std::shared_ptr<Buffer> raw_depth_u16() const { return raw_u16_; }
    // float metres: filtered from filter_level on, the unfiltered pyramid below it (level 0 is then
    // raw_depth_m() itself).
    std::shared_ptr<Buffer> depth(uint32_t level) const;
    std::shared_ptr<Buffer> vertex_map(uint32_t level) const;  // vec4, camera frame, metres
    std::shared_ptr<Buffer> normal_map(uint32_t level) const;  // vec4, camera frame, unit

private:
    struct Convert {
        bool pending = false;
        float inv_scale = 0.0f;
        float depth_min_m = 0.0f;
        float depth_max_m = 0.0f;
    };

    std::shared_ptr<Context> context_;
    BilateralParams params_;
    uint32_t filter_level_;
    std::vector<std::pair<uint32_t, uint32_t>> sizes_;
    std::shared_ptr<Kernel> convert_, bilateral_, pyramid_, vertex_normal_;
    std::shared_ptr<Buffer> raw_depth_m_, raw_u16_, unfiltered_;  // unfiltered_: level filter_level, before the filter
    std::vector<std::shared_ptr<Buffer>> depth_, vertex_, normal_;
    Convert convert_params_;

    void check_level(uint32_t level) const;
    void record_convert(CommandStream& stream) const;
    void record_bilateral(CommandStream& stream) const;
    void record_pyramid_step(CommandStream& stream, const Buffer& fine_m, uint32_t coarse_level,
                             const Buffer& coarse_m) const;
    void record_vertex_normal(CommandStream& stream, uint32_t level, const std::array<float, 4>& intr) const;
};

}  // namespace vkf
