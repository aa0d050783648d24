// Pose estimation (KinectFusion §3.5): projective data association of a live vertex/normal map
// against a world-frame model map and one GPU reduction of the point-to-plane normal equations per
// call (two dispatches: per-workgroup partial sums, then a Kahan sum into a host-readable result).
// The host (vkfusion.icp) solves the 6x6 system and drives the iterations.
//
// Result layout (kIcpTerms floats, see shaders/include/icp_terms.glsl): 0..20 upper triangle of
// J^T J row by row, 21..26 J^T r, 27 sum r^2, 28 inlier count, 29 valid live pixels, 30 sum of
// squared intensity residuals, 31 photometric pixels. The rotation
// part of J is taken about the model camera centre c (world): the increment x = (w, t) solves
// (J^T J) x = -(J^T r) and is applied as T_new = Tr(c) exp(x) Tr(-c) T_est.
//
// Also records the model pyramid (icp_downsample), rigid map transforms (icp_transform) and, for
// the photometric term, the live intensity pyramid (icp_intensity_convert, icp_intensity_downsample)
// down to band_shift levels coarser than the coarsest level asked for, the band-passed intensity of the
// levels ICP iterates at (icp_intensity_band) and the reference maps made from it (icp_intensity_gradient).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

namespace vkf {

class Buffer;
class CommandStream;
class Context;
class Kernel;

constexpr uint32_t kIcpTerms = 32;
constexpr uint32_t kIcpGroups = 128;  // most workgroups of the first pass (64 and 128 are equally fast on lavapipe)
constexpr uint32_t kIcpPixelsPerGroup = 1024;  // fewer groups for small levels: 16 pixels per invocation

// Workgroups of the first pass for a map of `pixels`: ceil(pixels / kIcpPixelsPerGroup) in
// [2, kIcpGroups] (on lavapipe a workgroup's fixed cost dominates the coarse levels).
uint32_t reduce_groups(uint64_t pixels);

// What the host supplies for one reduction. Poses are row-major 4x4 rigid transforms. No defaults
// of its own: the thresholds come from the caller (vkfusion.icp.ICP, from FusionConfig);
// make_icp_push rejects thresholds left 0.
struct IcpParams {
    std::array<double, 16> T_world_cam_est{};    // current estimate of the live camera pose
    std::array<double, 16> T_world_cam_model{};  // pose the model maps were rendered from
    std::array<double, 16> T_world_cam_reference{};  // pose the reference intensity was seen from (photometric)
    std::array<float, 4> intrinsics{};           // fx, fy, cx, cy of the level (pixels)
    float distance_threshold_m = 0.0f;           // > 0
    float angle_threshold_deg = 0.0f;            // in (0, 180]
    bool photometric = false;                    // add the photometric term (needs photometric_weight_m > 0)
    float intensity_huber = 1.0f;                // photometric residuals above it are weighed down (Huber), in (0, 1]
};

// Mirrors the push block of shaders/include/icp_terms.glsl.
struct IcpPush {
    float cam_to_world[12];    // rows of T_est (3x4)
    float world_to_model[12];  // rows of T_model^-1 (3x4)
    float intrinsics[4];
    uint32_t width;
    uint32_t height;
    float max_distance_m;
    float min_cos_angle;
};
static_assert(sizeof(IcpPush) == 128, "IcpPush must match the GLSL push block");

IcpPush make_icp_push(const IcpParams& params, uint32_t width, uint32_t height);

class Icp {
public:
    // width, height: level-0 map size; level l is max(1, width >> l) x max(1, height >> l).
    // use_subgroups: use subgroup arithmetic when the device has it (false forces the fallback).
    // noise_weights: weight correspondences by the depth noise model (shaders/include/icp_terms.glsl).
    // model_level: pyramid level of the caller's model maps (< levels); live levels finer than it
    // associate against it (ICP_MODEL_SHIFT), coarser levels are downsampled from it.
    // photometric_weight_m: metres of point-to-plane residual one unit of intensity weighs as in the
    // photometric term (0: no photometric term, and no intensity maps are allocated);
    // max_intensity_difference: photometric residuals above it (intensity in [0, 1]) are left out;
    // band_shift: each level's compared intensity is the level minus the one band_shift levels
    // coarser (its block means, icp_intensity_band; 1..8).
    Icp(std::shared_ptr<Context> context, uint32_t width, uint32_t height, uint32_t levels,
        bool use_subgroups, bool noise_weights, uint32_t model_level, float photometric_weight_m,
        float max_intensity_difference, uint32_t band_shift);

    uint32_t levels() const { return static_cast<uint32_t>(sizes_.size()); }
    uint32_t model_level() const { return model_level_; }
    std::array<uint32_t, 2> level_size(uint32_t level) const;
    bool uses_subgroups() const { return uses_subgroups_; }
    bool has_photometric() const { return !live_intensity_.empty(); }

    // Keeps the model maps of level model_level (world frame) and records their downsampling
    // into the coarser levels (max_spread_m: as record_downsample).
    void record_model_pyramid(CommandStream& stream, std::shared_ptr<Buffer> model_vertex,
                              std::shared_ptr<Buffer> model_normal, float max_spread_m);
    // One reduction at `level` into the result buffer (stage "icp"); read it after stream.wait().
    // With params.photometric it writes T_world_cam_reference and intensity_huber into a
    // host-visible buffer the kernel reads: no reduction recorded earlier may still be in flight.
    void record_reduce(CommandStream& stream, uint32_t level, const Buffer& live_vertex, const Buffer& live_normal,
                       const IcpParams& params);
    std::array<float, kIcpTerms> read_result() const;

    // The live intensity of `levels` from a packed RGBA8 colour image of the level-0 size (stage
    // "icp_intensity"): icp_intensity_convert, icp_intensity_downsample level by level down to
    // band_shift levels below the coarsest of `levels`, then icp_intensity_band for each of them.
    void record_intensity(CommandStream& stream, const Buffer& colour, const std::vector<uint32_t>& levels) const;
    // The reference maps (intensity and gradient, icp_intensity_gradient) of `levels` from the live
    // intensity pyramid as it stands (stage "icp_intensity"): record it before the next frame's
    // record_intensity to keep that frame as the reference (only the levels ICP iterates at are read).
    void record_reference(CommandStream& stream, const std::vector<uint32_t>& levels) const;
    // Level `level` of the live band-passed intensity (float) and reference (vec4) maps; throws
    // without the photometric term.
    std::shared_ptr<Buffer> live_intensity(uint32_t level) const;
    std::shared_ptr<Buffer> reference_intensity(uint32_t level) const;

    // Halves a vertex/normal map pair of src_width x src_height into dst (icp_downsample).
    void record_downsample(CommandStream& stream, const Buffer& src_vertex, const Buffer& src_normal,
                           uint32_t src_width, uint32_t src_height, const Buffer& dst_vertex,
                           const Buffer& dst_normal, float max_spread_m) const;
    // dst = T * src for `pixels` entries (icp_transform); T row-major 4x4 rigid.
    void record_transform(CommandStream& stream, const Buffer& src_vertex, const Buffer& src_normal,
                          const std::array<double, 16>& T, uint32_t pixels, const Buffer& dst_vertex,
                          const Buffer& dst_normal) const;

private:
    std::shared_ptr<Context> context_;
    std::vector<std::array<uint32_t, 2>> sizes_;
    bool uses_subgroups_ = false;
    uint32_t model_level_ = 0;
    std::vector<std::shared_ptr<Kernel>> reduce_;  // by model shift 0..model_level
    std::vector<std::shared_ptr<Kernel>> reduce_photometric_;  // the same with ICP_PHOTOMETRIC = 1
    std::shared_ptr<Kernel> intensity_convert_;
    std::shared_ptr<Kernel> intensity_downsample_;
    std::shared_ptr<Kernel> intensity_gradient_;
    std::shared_ptr<Kernel> intensity_band_;
    uint32_t band_shift_ = 0;
    std::vector<std::shared_ptr<Buffer>> pyramid_;  // intensity levels 0..levels - 1 + band_shift_ (float)
    std::vector<std::shared_ptr<Buffer>> live_intensity_;  // band-passed, per ICP level (float); empty without the term
    std::vector<std::shared_ptr<Buffer>> reference_;       // per level (vec4)
    std::shared_ptr<Buffer> no_intensity_;  // bound for the unused intensity bindings without the term
    std::shared_ptr<Buffer> reference_pose_;  // rows of T_world_cam_reference^-1, Huber's threshold (4 vec4, host-visible)
    std::shared_ptr<Kernel> reduce_final_;
    std::shared_ptr<Kernel> downsample_;
    std::shared_ptr<Kernel> transform_;
    std::shared_ptr<Buffer> partial_;
    std::shared_ptr<Buffer> result_;
    std::vector<std::shared_ptr<Buffer>> model_vertex_;  // per level >= model_level; that one is the caller's
    std::vector<std::shared_ptr<Buffer>> model_normal_;

    uint64_t map_bytes(uint32_t level) const;
};

}  // namespace vkf
