// Dense TSDF voxel storage split into slabs that each fit maxStorageBufferRange (layout in
// shaders/include/tsdf_voxel.glsl), plus one occupancy flag per brick of 8^3 voxels (non-zero once
// a voxel of the brick has weight > 0; integration sets them, clear resets them, an upload
// recomputes them). Shared by integration, raycast, render and marching cubes.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

namespace vkf {

class Buffer;
class CommandStream;
class Context;

// No defaults of its own: the caller sets every field (vkfusion.maps.TSDFVolume, from
// vkfusion/config.py); VoxelGrid rejects a resolution, voxel size, truncation or max weight left 0.
struct GridDesc {
    std::array<uint32_t, 3> resolution{0, 0, 0};
    float voxel_size_m = 0.0f;
    std::array<float, 3> origin_m{0.0f, 0.0f, 0.0f};  // corner of voxel (0, 0, 0)
    float truncation_m = 0.0f;
    float max_weight = 0.0f;
    bool color = false;
};

class VoxelGrid {
public:
    static constexpr uint32_t kSlabShift = 25;
    static constexpr uint64_t kSlabVoxels = uint64_t(1) << kSlabShift;
    static constexpr uint32_t kMaxSlabs = 4;
    static constexpr uint32_t kEmptyVoxel = 0x00007fff;
    static constexpr uint32_t kEmptyColor = 0;
    static constexpr uint32_t kBrickShift = 3;  // bricks of 8^3 voxels

    // Throws std::invalid_argument for a non-positive size, truncation or weight, or a volume of
    // more than kMaxSlabs * kSlabVoxels voxels (512^3).
    VoxelGrid(std::shared_ptr<Context> context, const GridDesc& desc);

    const GridDesc& desc() const { return desc_; }
    uint64_t voxel_count() const { return count_; }
    uint32_t slab_count() const { return static_cast<uint32_t>(tsdf_.size()); }
    // Four buffers for the four TSDF bindings (absent slabs repeat slab 0, never accessed).
    std::vector<const Buffer*> tsdf_bindings() const;
    // Four buffers for the colour bindings (the TSDF slabs stand in when colour is off).
    std::vector<const Buffer*> color_bindings() const;

    // Bricks per axis ((resolution + 7) / 8) and in all; the flags buffer holds one uint per brick.
    std::array<uint32_t, 3> brick_resolution() const { return bricks_res_; }
    uint64_t brick_count() const { return uint64_t(bricks_res_[0]) * bricks_res_[1] * bricks_res_[2]; }
    const Buffer& brick_flags() const { return *bricks_; }

    void record_clear(CommandStream& stream) const;
    // Immediate clear, upload and download of all voxels in linear order (setup and readback).
    void clear();
    void upload_tsdf(const uint32_t* packed);
    void download_tsdf(uint32_t* packed) const;
    void upload_color(const uint32_t* packed);
    void download_color(uint32_t* packed) const;
    // brick_count() flags in linear brick order (bx fastest).
    void download_brick_flags(uint32_t* flags) const;

private:
    std::shared_ptr<Context> context_;
    GridDesc desc_;
    uint64_t count_ = 0;
    std::vector<std::shared_ptr<Buffer>> tsdf_;
    std::vector<std::shared_ptr<Buffer>> color_;
    std::array<uint32_t, 3> bricks_res_{};
    std::shared_ptr<Buffer> bricks_;

    std::vector<const Buffer*> four(const std::vector<std::shared_ptr<Buffer>>& slabs) const;
};

}  // namespace vkf
