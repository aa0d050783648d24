// The sparse map: KinectFusion surface reconstruction (§3.3) and surface prediction (§3.4) on a
// BlockMap of 8^3-voxel blocks allocated as depth observes them, plus a graphics render. World
// voxel v has its centre at (v + 0.5) * voxel_size_m (world origin = a voxel corner). Work is
// recorded into a caller's CommandStream; nothing here waits except finish_integration (one
// readback of the counters). Poses and intrinsics as surface_prediction.hpp says.
//
// An integration (record_integrate, shaders/block_*.comp then sparse_tsdf_integrate.comp):
// block_request requests the blocks the depth image's truncation band can reach (the dense
// map's brick-marking rule on the world block grid; pixel blocks that reach a missing block are
// requested again by its claiming variant), block_publish allocates the new ones,
// block_retry rounds settle requests that met a claim in progress, block_neighbors links the new
// blocks to their neighbours, block_list lists the requested (visible) blocks, and those are
// integrated with the dense map's per-voxel rule. After the submission, finish_integration() reads the counters: when the pool or
// a list ran full it grows them and returns false, and the caller records the same integration
// again, which integrates only the blocks still missing (the frame id is kept until an
// integration completes). When the pool cannot grow (max_blocks, or the device's memory), the
// blocks that did not fit are counted in dropped_blocks() and the integration completes; so are
// the requests a deferred list dropped when the lists cannot grow (max_deferred).
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <utility>
#include <vector>

#include "block_map.hpp"
#include "kernel.hpp"
#include "surface_prediction.hpp"
#include "tsdf_volume.hpp"

namespace vkf {

class SparseTsdfVolume {
public:
    SparseTsdfVolume(std::shared_ptr<Context> context, const SparseDesc& desc);
    ~SparseTsdfVolume();

    const SparseDesc& desc() const { return map_->desc(); }
    std::shared_ptr<BlockMap> map() const { return map_; }

    // Records one integration (see the header). depth_m: float[width * height] metres, 0 invalid;
    // color: uint[width * height] packed RGBA8 or nullptr (used only when the map has colour).
    void record_integrate(CommandStream& stream, const Buffer& depth_m, const Buffer* color, uint32_t width,
                          uint32_t height, const std::array<float, 4>& intrinsics,
                          const std::array<float, 16>& T_world_cam, Weighting weighting);
    // After the recorded integration's submission finished: true when it fused every block it
    // requested (or reported those that could not fit in dropped_blocks()); false when the map grew
    // and the same integration must be recorded again to fuse the blocks still missing.
    bool finish_integration();
    // With caller_makes_room(true), a frame that finds the pool full and unable to grow does not
    // drop the blocks it could not allocate: finish_integration() returns false with room_needed()
    // > 0, and the caller frees slots (remove_blocks) before recording the integration again, or
    // calls drop_refused() to count them as dropped and end the frame.
    void set_caller_makes_room(bool on) { caller_makes_room_ = on; }
    uint32_t room_needed() const { return room_needed_; }
    void drop_refused();
    // Counters of the last finished integration submission.
    const IntegrationStats& last_stats() const { return stats_; }
    // Block requests dropped because the map could not grow: new blocks the pool refused, and
    // requests a deferred list had no room for (block_alloc.glsl) when the lists could not grow.
    // Counted once per refusal: a block refused in several frames or allocation rounds, or by
    // several requests, counts each time.
    uint64_t dropped_blocks() const { return dropped_; }

    // As TsdfVolume::record_raycast. Without a hint the rays first take the z range of the
    // allocated blocks per 8 x 8 pixel tile (block_range.comp).
    void record_raycast(CommandStream& stream, RaycastTargets& targets, const std::array<float, 4>& intrinsics,
                        const std::array<float, 16>& T_world_cam, float min_depth_m, float max_depth_m,
                        const Buffer* hint_depth_m = nullptr, float hint_window_m = 0.0f);
    void record_render(CommandStream& stream, RenderTargets& targets, const LookAtCamera& camera, RenderMode mode,
                       const std::array<float, 3>& light_dir, bool headlight);
    // Packed voxels (TSDF, or colour with `color`) of the box of world voxels origin + [0, box),
    // x fastest; unallocated voxels read as empty (waits). Throws std::invalid_argument for an
    // empty box or colour on a map without.
    std::vector<uint32_t> gather(const std::array<int32_t, 3>& origin, const std::array<uint32_t, 3>& box,
                                 bool color);
    // Empties the map (immediate).
    void reset();
    // Replaces the map's blocks (BlockMap::upload) and rebuilds the hash and the neighbourhood
    // (immediate).
    void upload(const std::vector<int32_t>& keys, const std::vector<uint32_t>& tsdf,
                const std::vector<uint32_t>& color);

    // Streaming (vkfusion.maps.SparseTSDFVolume moves blocks between device and host memory
    // between frames; each call is immediate and throws std::logic_error while an integration
    // awaits finish_integration()).
    // Id of the frame integrated last (BlockMap::download_last_frame compares with it).
    uint32_t frame() const { return frame_; }
    // Free slots the map keeps ahead of a frame: the most blocks a frame has allocated, >= 1024.
    uint32_t headroom() const;
    // The most blocks one frame has allocated (the first view excepted).
    uint32_t max_new_per_frame() const { return max_new_per_frame_; }
    // Removes the blocks in `slots` (distinct, each < allocated()): the others are moved down to
    // slots [0, allocated() - n) and the hash and neighbourhood rebuilt.
    void remove_blocks(const std::vector<uint32_t>& slots);
    // Adds blocks whose keys the map does not hold (the caller's promise) at the end of the pool,
    // as requested in the last frame (last_frame 2 frame()), and links them; false, changing nothing, when they do not fit.
    bool insert_blocks(const BlockData& blocks);
    // Replaces the voxels of allocated blocks (BlockMap::write_voxels; keys unchanged).
    void write_voxels(const std::vector<uint32_t>& slots, const std::vector<uint32_t>& tsdf,
                      const std::vector<uint32_t>& color);

private:
    std::shared_ptr<Context> context_;
    std::shared_ptr<BlockMap> map_;
    std::shared_ptr<Kernel> request_, claim_, retry_, publish_, neighbors_, insert_, list_, range_;
    KernelVariants integrate_, raycast_, gather_;  // by page count (and the integration's options)
    std::array<std::unique_ptr<Shading>, BlockMap::kMaxPages> shading_;  // per page count
    std::shared_ptr<Buffer> no_hint_;
    std::map<std::pair<uint32_t, uint32_t>, std::shared_ptr<Buffer>> ranges_;  // per image size
    std::map<std::pair<uint32_t, uint32_t>, std::shared_ptr<Buffer>> tiles_;   // per image size
    IntegrationStats stats_;
    uint32_t frame_ = 0;           // id of the frame being integrated (block_alloc.glsl last_frame)
    bool frame_complete_ = true;   // the next record_integrate starts a new frame
    bool caller_makes_room_ = false;
    uint32_t room_needed_ = 0;     // blocks the last round found no room for (caller_makes_room_)
    bool pending_ = false;         // an integration was recorded; finish_integration is due
    uint32_t frame_new_ = 0;       // blocks the current frame allocated so far
    uint32_t max_new_per_frame_ = 0;
    uint64_t dropped_ = 0;

    void record_allocation(CommandStream& stream, const Buffer& depth_m, uint32_t width, uint32_t height,
                           const std::array<float, 4>& intrinsics, const std::array<float, 16>& T_world_cam);
    void record_publish(CommandStream& stream);
    void record_neighbors(CommandStream& stream);
    void rebuild(uint32_t first, bool clear_index);
    const Buffer& range_buffer(uint32_t width, uint32_t height);
    const Buffer& tile_buffer(uint32_t width, uint32_t height);
    void grow_ahead();
    uint32_t next_capacity(uint32_t needed) const;
    void end_frame();
    uint32_t pages() const;
};

}  // namespace vkf
