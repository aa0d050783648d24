#include "icp.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "buffer.hpp"
#include "command_stream.hpp"
#include "context.hpp"
#include "kernel.hpp"

namespace vkf {
namespace {

constexpr uint64_t kVec4Bytes = 16;
constexpr double kPi = 3.14159265358979323846;

struct DownsamplePush {
    uint32_t src_width;
    uint32_t src_height;
    float max_spread_m;
    uint32_t pad;
};
static_assert(sizeof(DownsamplePush) == 16, "DownsamplePush must match icp_downsample.comp");

struct TransformPush {
    float rows[12];
    uint32_t n;
    uint32_t pad[3];
};
static_assert(sizeof(TransformPush) == 64, "TransformPush must match icp_transform.comp");

struct FinalPush {
    uint32_t groups;
};
static_assert(sizeof(FinalPush) == 4, "FinalPush must match icp_reduce_final.comp");

struct CountPush {
    uint32_t count;
};
static_assert(sizeof(CountPush) == 4, "CountPush must match icp_intensity_convert.comp");

struct SizePush {
    uint32_t width;
    uint32_t height;
};
static_assert(sizeof(SizePush) == 8, "SizePush must match icp_intensity_downsample.comp and icp_intensity_gradient.comp");

struct BandPush {
    uint32_t width;
    uint32_t height;
    uint32_t coarse_width;
    uint32_t coarse_height;
    uint32_t shift;
};
static_assert(sizeof(BandPush) == 20, "BandPush must match icp_intensity_band.comp");

uint32_t float_bits(float value) {
    uint32_t bits;
    std::memcpy(&bits, &value, sizeof(bits));
    return bits;
}

void rows_3x4(const std::array<double, 16>& T, float* out) {
    for (int i = 0; i < 12; ++i) out[i] = static_cast<float>(T[i]);
}

// Inverse of a row-major rigid transform: [R^T | -R^T t].
std::array<double, 16> rigid_inverse(const std::array<double, 16>& T) {
    std::array<double, 16> inv{};
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) inv[4 * i + j] = T[4 * j + i];
        inv[4 * i + 3] = -(T[i] * T[3] + T[4 + i] * T[7] + T[8 + i] * T[11]);
    }
    inv[15] = 1.0;
    return inv;
}

void require_bytes(const Buffer& buffer, uint64_t bytes, const char* what) {
    if (buffer.size() < bytes)
        throw std::invalid_argument(std::string(what) + " buffer '" + buffer.label() + "' has " +
                                    std::to_string(buffer.size()) + " bytes, needs " + std::to_string(bytes));
}

}  // namespace

uint32_t reduce_groups(uint64_t pixels) {
    uint64_t groups = (pixels + kIcpPixelsPerGroup - 1) / kIcpPixelsPerGroup;
    return static_cast<uint32_t>(std::clamp<uint64_t>(groups, 2, kIcpGroups));
}

IcpPush make_icp_push(const IcpParams& params, uint32_t width, uint32_t height) {
    if (!(params.distance_threshold_m > 0.0f) || !std::isfinite(params.distance_threshold_m))
        throw std::invalid_argument("Icp: distance_threshold_m must be finite and > 0");
    if (!(params.angle_threshold_deg > 0.0f && params.angle_threshold_deg <= 180.0f))
        throw std::invalid_argument("Icp: angle_threshold_deg must be in (0, 180]");
    IcpPush push{};
    rows_3x4(params.T_world_cam_est, push.cam_to_world);
    rows_3x4(rigid_inverse(params.T_world_cam_model), push.world_to_model);
    for (int i = 0; i < 4; ++i) push.intrinsics[i] = params.intrinsics[i];
    push.width = width;
    push.height = height;
    push.max_distance_m = params.distance_threshold_m;
    push.min_cos_angle = static_cast<float>(std::cos(params.angle_threshold_deg * kPi / 180.0));
    return push;
}

Icp::Icp(std::shared_ptr<Context> context, uint32_t width, uint32_t height, uint32_t levels, bool use_subgroups,
         bool noise_weights, uint32_t model_level, float photometric_weight_m, float max_intensity_difference,
         uint32_t band_shift)
    : context_(std::move(context)), model_level_(model_level), band_shift_(band_shift) {
    if (width == 0 || height == 0) throw std::invalid_argument("Icp: width and height must be > 0");
    if (levels == 0 || levels > 16) throw std::invalid_argument("Icp: levels must be in 1..16");
    if (model_level >= levels)
        throw std::invalid_argument("Icp: model_level " + std::to_string(model_level) + " must be < levels " +
                                    std::to_string(levels));
    for (uint32_t l = 0; l < levels; ++l) sizes_.push_back({std::max(1u, width >> l), std::max(1u, height >> l)});
    if (!(photometric_weight_m >= 0.0f) || !std::isfinite(photometric_weight_m))
        throw std::invalid_argument("Icp: photometric_weight_m must be finite and >= 0");
    bool photometric = photometric_weight_m > 0.0f;
    if (photometric && !(max_intensity_difference > 0.0f && max_intensity_difference <= 1.0f))
        throw std::invalid_argument("Icp: max_intensity_difference must be in (0, 1]");
    if (photometric && (band_shift < 1 || band_shift > 8))
        throw std::invalid_argument("Icp: band_shift must be in 1..8, got " + std::to_string(band_shift));
    uses_subgroups_ = use_subgroups && context_->selected().subgroup_arithmetic;
    auto reduce = [&](const std::vector<uint32_t>& specialization) {
        return load_kernel(context_, uses_subgroups_ ? "icp_reduce" : "icp_reduce_shared", sizeof(IcpPush),
                           specialization);
    };
    uint32_t weights = noise_weights ? 1u : 0u;
    for (uint32_t shift = 0; shift <= model_level; ++shift) {
        reduce_.push_back(reduce({weights, shift, 0u, 0u, 0u}));
        if (photometric)
            reduce_photometric_.push_back(reduce({weights, shift, 1u, float_bits(photometric_weight_m),
                                                  float_bits(max_intensity_difference)}));
    }
    reduce_final_ = load_kernel(context_, "icp_reduce_final", sizeof(FinalPush));
    downsample_ = load_kernel(context_, "icp_downsample", sizeof(DownsamplePush));
    transform_ = load_kernel(context_, "icp_transform", sizeof(TransformPush));
    partial_ = std::make_shared<Buffer>(context_, uint64_t(kIcpGroups) * kIcpTerms * 4, MemoryKind::Device,
                                        "icp partial sums");
    result_ = std::make_shared<Buffer>(context_, uint64_t(kIcpTerms) * 4, MemoryKind::Readback, "icp result");
    no_intensity_ = std::make_shared<Buffer>(context_, kVec4Bytes, MemoryKind::Device, "icp no intensity");
    reference_pose_ = std::make_shared<Buffer>(context_, 4 * kVec4Bytes, MemoryKind::Upload, "icp photometric");
    if (photometric) {
        intensity_convert_ = load_kernel(context_, "icp_intensity_convert", sizeof(CountPush));
        intensity_downsample_ = load_kernel(context_, "icp_intensity_downsample", sizeof(SizePush));
        intensity_gradient_ = load_kernel(context_, "icp_intensity_gradient", sizeof(SizePush));
        intensity_band_ = load_kernel(context_, "icp_intensity_band", sizeof(BandPush));
        for (uint32_t l = 0; l < levels + band_shift; ++l) {
            uint64_t pixels = uint64_t(std::max(1u, width >> l)) * std::max(1u, height >> l);
            pyramid_.push_back(std::make_shared<Buffer>(context_, pixels * 4, MemoryKind::Device,
                                                        "icp intensity pyramid level " + std::to_string(l)));
        }
        for (uint32_t l = 0; l < levels; ++l) {
            std::string tag = " level " + std::to_string(l);
            uint64_t pixels = uint64_t(sizes_[l][0]) * sizes_[l][1];
            live_intensity_.push_back(
                std::make_shared<Buffer>(context_, pixels * 4, MemoryKind::Device, "icp live intensity" + tag));
            reference_.push_back(std::make_shared<Buffer>(context_, pixels * kVec4Bytes, MemoryKind::Device,
                                                          "icp reference intensity" + tag));
        }
    }
    model_vertex_.resize(levels);
    model_normal_.resize(levels);
    for (uint32_t l = model_level + 1; l < levels; ++l) {
        std::string tag = " level " + std::to_string(l);
        model_vertex_[l] = std::make_shared<Buffer>(context_, map_bytes(l), MemoryKind::Device, "icp model vertex" + tag);
        model_normal_[l] = std::make_shared<Buffer>(context_, map_bytes(l), MemoryKind::Device, "icp model normal" + tag);
    }
}

std::array<uint32_t, 2> Icp::level_size(uint32_t level) const {
    if (level >= sizes_.size()) throw std::invalid_argument("Icp: level " + std::to_string(level) + " out of range");
    return sizes_[level];
}

uint64_t Icp::map_bytes(uint32_t level) const {
    auto s = level_size(level);
    return uint64_t(s[0]) * s[1] * kVec4Bytes;
}

void Icp::record_model_pyramid(CommandStream& stream, std::shared_ptr<Buffer> model_vertex,
                               std::shared_ptr<Buffer> model_normal, float max_spread_m) {
    if (!model_vertex || !model_normal) throw std::invalid_argument("Icp: model maps must not be null");
    require_bytes(*model_vertex, map_bytes(model_level_), "model vertex");
    require_bytes(*model_normal, map_bytes(model_level_), "model normal");
    model_vertex_[model_level_] = std::move(model_vertex);
    model_normal_[model_level_] = std::move(model_normal);
    stream.begin_stage("icp_pyramid");
    for (uint32_t l = model_level_ + 1; l < levels(); ++l) {
        if (l > model_level_ + 1) stream.barrier();
        auto s = sizes_[l - 1];
        record_downsample(stream, *model_vertex_[l - 1], *model_normal_[l - 1], s[0], s[1], *model_vertex_[l],
                          *model_normal_[l], max_spread_m);
    }
    stream.end_stage();
}

void Icp::record_reduce(CommandStream& stream, uint32_t level, const Buffer& live_vertex, const Buffer& live_normal,
                        const IcpParams& params) {
    auto s = level_size(level);
    if (!model_vertex_[model_level_]) throw std::logic_error("Icp::record_reduce before record_model_pyramid");
    uint32_t model = std::max(level, model_level_);
    require_bytes(live_vertex, map_bytes(level), "live vertex");
    require_bytes(live_normal, map_bytes(level), "live normal");
    if (params.photometric && !has_photometric())
        throw std::invalid_argument("Icp: the photometric term needs photometric_weight_m > 0 at construction");
    IcpPush push = make_icp_push(params, s[0], s[1]);
    FinalPush final_push{reduce_groups(s[0] * s[1])};
    const Kernel& kernel = params.photometric ? *reduce_photometric_[model - level] : *reduce_[model - level];
    const Buffer* live_i = params.photometric ? live_intensity_[level].get() : no_intensity_.get();
    const Buffer* reference = params.photometric ? reference_[level].get() : no_intensity_.get();
    if (params.photometric) {
        if (!(params.intensity_huber > 0.0f && params.intensity_huber <= 1.0f))
            throw std::invalid_argument("Icp: intensity_huber must be in (0, 1]");
        float block[16] = {};
        rows_3x4(rigid_inverse(params.T_world_cam_reference), block);
        block[12] = params.intensity_huber;
        reference_pose_->upload(block, sizeof(block));
    }
    stream.begin_stage("icp");
    stream.dispatch(kernel,
                    {&live_vertex, &live_normal, model_vertex_[model].get(), model_normal_[model].get(), partial_.get(),
                     live_i, reference, reference_pose_.get()},
                    &push, sizeof(push), final_push.groups);
    stream.barrier();
    stream.dispatch(*reduce_final_, {partial_.get(), result_.get()}, &final_push, sizeof(final_push), 1);
    stream.end_stage();
}

std::array<float, kIcpTerms> Icp::read_result() const {
    std::array<float, kIcpTerms> out{};
    result_->download(out.data(), sizeof(out));
    return out;
}

void Icp::record_intensity(CommandStream& stream, const Buffer& colour, const std::vector<uint32_t>& levels) const {
    if (!has_photometric()) throw std::invalid_argument("Icp: record_intensity without the photometric term");
    for (uint32_t l : levels) level_size(l);
    uint64_t pixels = uint64_t(sizes_[0][0]) * sizes_[0][1];
    require_bytes(colour, pixels * 4, "colour");
    CountPush count{static_cast<uint32_t>(pixels)};
    auto size_of = [&](uint32_t l) {
        return std::array<uint32_t, 2>{std::max(1u, sizes_[0][0] >> l), std::max(1u, sizes_[0][1] >> l)};
    };
    stream.begin_stage("icp_intensity");
    uint32_t coarsest = 0;
    for (uint32_t l : levels) coarsest = std::max(coarsest, l + band_shift_);
    stream.dispatch_threads(*intensity_convert_, {&colour, pyramid_[0].get()}, &count, sizeof(count), count.count);
    for (uint32_t l = 1; l <= coarsest; ++l) {
        stream.barrier();
        auto src = size_of(l - 1), dst = size_of(l);
        SizePush size{src[0], src[1]};
        stream.dispatch_threads(*intensity_downsample_, {pyramid_[l - 1].get(), pyramid_[l].get()}, &size,
                                sizeof(size), dst[0], dst[1]);
    }
    stream.barrier();
    for (uint32_t l : levels) {
        auto coarse = size_of(l + band_shift_);
        BandPush band{sizes_[l][0], sizes_[l][1], coarse[0], coarse[1], band_shift_};
        stream.dispatch_threads(*intensity_band_, {pyramid_[l].get(), pyramid_[l + band_shift_].get(),
                                                   live_intensity_[l].get()},
                                &band, sizeof(band), band.width, band.height);
    }
    stream.end_stage();
}

void Icp::record_reference(CommandStream& stream, const std::vector<uint32_t>& levels) const {
    if (!has_photometric()) throw std::invalid_argument("Icp: record_reference without the photometric term");
    for (uint32_t l : levels) level_size(l);
    stream.begin_stage("icp_intensity");
    for (uint32_t l : levels) {
        SizePush size{sizes_[l][0], sizes_[l][1]};
        stream.dispatch_threads(*intensity_gradient_, {live_intensity_[l].get(), reference_[l].get()}, &size,
                                sizeof(size), size.width, size.height);
    }
    stream.end_stage();
}

std::shared_ptr<Buffer> Icp::live_intensity(uint32_t level) const {
    if (!has_photometric()) throw std::invalid_argument("Icp: no intensity maps without the photometric term");
    level_size(level);
    return live_intensity_[level];
}

std::shared_ptr<Buffer> Icp::reference_intensity(uint32_t level) const {
    if (!has_photometric()) throw std::invalid_argument("Icp: no intensity maps without the photometric term");
    level_size(level);
    return reference_[level];
}

void Icp::record_downsample(CommandStream& stream, const Buffer& src_vertex, const Buffer& src_normal,
                            uint32_t src_width, uint32_t src_height, const Buffer& dst_vertex,
                            const Buffer& dst_normal, float max_spread_m) const {
    if (src_width == 0 || src_height == 0) throw std::invalid_argument("Icp: downsample source size must be > 0");
    uint32_t dw = std::max(1u, src_width / 2), dh = std::max(1u, src_height / 2);
    require_bytes(src_vertex, uint64_t(src_width) * src_height * kVec4Bytes, "downsample source vertex");
    require_bytes(src_normal, uint64_t(src_width) * src_height * kVec4Bytes, "downsample source normal");
    require_bytes(dst_vertex, uint64_t(dw) * dh * kVec4Bytes, "downsample output vertex");
    require_bytes(dst_normal, uint64_t(dw) * dh * kVec4Bytes, "downsample output normal");
    DownsamplePush push{src_width, src_height, max_spread_m, 0};
    stream.dispatch_threads(*downsample_, {&src_vertex, &src_normal, &dst_vertex, &dst_normal}, &push, sizeof(push),
                            dw, dh);
}

void Icp::record_transform(CommandStream& stream, const Buffer& src_vertex, const Buffer& src_normal,
                           const std::array<double, 16>& T, uint32_t pixels, const Buffer& dst_vertex,
                           const Buffer& dst_normal) const {
    uint64_t bytes = uint64_t(pixels) * kVec4Bytes;
    require_bytes(src_vertex, bytes, "transform source vertex");
    require_bytes(src_normal, bytes, "transform source normal");
    require_bytes(dst_vertex, bytes, "transform output vertex");
    require_bytes(dst_normal, bytes, "transform output normal");
    TransformPush push{};
    rows_3x4(T, push.rows);
    push.n = pixels;
    stream.dispatch_threads(*transform_, {&src_vertex, &src_normal, &dst_vertex, &dst_normal}, &push, sizeof(push),
                            pixels);
}

}  // namespace vkf
