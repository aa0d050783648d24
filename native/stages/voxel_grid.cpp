#include "voxel_grid.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "buffer.hpp"
#include "command_stream.hpp"
#include "context.hpp"

namespace vkf {
namespace {

void validate(const GridDesc& d) {
    for (int a = 0; a < 3; ++a)
        if (d.resolution[a] == 0) throw std::invalid_argument("resolution must be >= 1 voxel on every axis");
    if (!(d.voxel_size_m > 0.0f) || !std::isfinite(d.voxel_size_m))
        throw std::invalid_argument("voxel_size_m must be a positive finite number of metres");
    if (!(d.truncation_m > 0.0f) || !std::isfinite(d.truncation_m))
        throw std::invalid_argument("truncation_m must be a positive finite number of metres");
    if (!(d.max_weight > 0.0f) || !std::isfinite(d.max_weight))
        throw std::invalid_argument("max_weight must be positive and finite");
    for (float o : d.origin_m)
        if (!std::isfinite(o)) throw std::invalid_argument("origin_m must be finite");
}

std::vector<std::shared_ptr<Buffer>> make_slabs(const std::shared_ptr<Context>& context, uint64_t count,
                                                const std::string& label) {
    std::vector<std::shared_ptr<Buffer>> slabs;
    for (uint64_t first = 0; first < count; first += VoxelGrid::kSlabVoxels) {
        uint64_t voxels = std::min(VoxelGrid::kSlabVoxels, count - first);
        slabs.push_back(std::make_shared<Buffer>(context, voxels * 4, MemoryKind::Device,
                                                 label + " slab " + std::to_string(slabs.size())));
    }
    return slabs;
}

template <typename F>
void for_each_slab(const std::vector<std::shared_ptr<Buffer>>& slabs, F f) {
    uint64_t first = 0;
    for (const auto& slab : slabs) {
        f(*slab, first);
        first += slab->size() / 4;
    }
}

}  // namespace

VoxelGrid::VoxelGrid(std::shared_ptr<Context> context, const GridDesc& desc)
    : context_(std::move(context)), desc_(desc) {
    validate(desc_);
    count_ = uint64_t(desc_.resolution[0]) * desc_.resolution[1] * desc_.resolution[2];
    if (count_ > kMaxSlabs * kSlabVoxels)
        throw std::invalid_argument("a volume of " + std::to_string(count_) + " voxels exceeds the maximum of " +
                                    std::to_string(kMaxSlabs * kSlabVoxels) + " (512^3)");
    tsdf_ = make_slabs(context_, count_, "tsdf");
    if (desc_.color) color_ = make_slabs(context_, count_, "color");
    for (int a = 0; a < 3; ++a) bricks_res_[a] = (desc_.resolution[a] + (1u << kBrickShift) - 1) >> kBrickShift;
    bricks_ = std::make_shared<Buffer>(context_, brick_count() * 4, MemoryKind::Device, "tsdf brick flags");
    clear();
}

std::vector<const Buffer*> VoxelGrid::four(const std::vector<std::shared_ptr<Buffer>>& slabs) const {
    std::vector<const Buffer*> out;
    for (uint32_t s = 0; s < kMaxSlabs; ++s) out.push_back(s < slabs.size() ? slabs[s].get() : slabs[0].get());
    return out;
}

std::vector<const Buffer*> VoxelGrid::tsdf_bindings() const { return four(tsdf_); }

std::vector<const Buffer*> VoxelGrid::color_bindings() const { return four(desc_.color ? color_ : tsdf_); }

void VoxelGrid::record_clear(CommandStream& stream) const {
    for (const auto& slab : tsdf_) stream.fill(*slab, kEmptyVoxel);
    for (const auto& slab : color_) stream.fill(*slab, kEmptyColor);
    stream.fill(*bricks_, 0);
}

void VoxelGrid::clear() {
    context_->run_now([&](VkCommandBuffer cmd) {
        for (const auto& slab : tsdf_) vkCmdFillBuffer(cmd, slab->handle(), 0, VK_WHOLE_SIZE, kEmptyVoxel);
        for (const auto& slab : color_) vkCmdFillBuffer(cmd, slab->handle(), 0, VK_WHOLE_SIZE, kEmptyColor);
        vkCmdFillBuffer(cmd, bricks_->handle(), 0, VK_WHOLE_SIZE, 0);
    });
}

void VoxelGrid::upload_tsdf(const uint32_t* packed) {
    for_each_slab(tsdf_, [&](Buffer& slab, uint64_t first) { slab.upload(packed + first, slab.size()); });
    std::vector<uint32_t> flags(brick_count(), 0);
    const auto& r = desc_.resolution;
    uint64_t index = 0;
    for (uint32_t k = 0; k < r[2]; ++k)
        for (uint32_t j = 0; j < r[1]; ++j) {
            uint32_t* row = flags.data() + bricks_res_[0] * ((j >> kBrickShift) + bricks_res_[1] * (k >> kBrickShift));
            for (uint32_t i = 0; i < r[0]; ++i, ++index)
                if (packed[index] >> 16) row[i >> kBrickShift] = 1;
        }
    bricks_->upload(flags.data(), flags.size() * 4);
}

void VoxelGrid::download_brick_flags(uint32_t* flags) const { bricks_->download(flags, brick_count() * 4); }

void VoxelGrid::download_tsdf(uint32_t* packed) const {
    for_each_slab(tsdf_, [&](Buffer& slab, uint64_t first) { slab.download(packed + first, slab.size()); });
}

void VoxelGrid::upload_color(const uint32_t* packed) {
    if (!desc_.color) throw std::invalid_argument("this volume has no colour");
    for_each_slab(color_, [&](Buffer& slab, uint64_t first) { slab.upload(packed + first, slab.size()); });
}

void VoxelGrid::download_color(uint32_t* packed) const {
    if (!desc_.color) throw std::invalid_argument("this volume has no colour");
    for_each_slab(color_, [&](Buffer& slab, uint64_t first) { slab.download(packed + first, slab.size()); });
}

}  // namespace vkf
