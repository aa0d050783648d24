// The sparse voxel-block map's storage (layout in shaders/include/block_map.glsl): a pool of blocks
// of 8^3 voxels allocated on the GPU as depth observes them, a hash from block coordinates to pool
// slots, the block neighbourhood, and the per-integration lists and counters. Shared by the sparse
// integration, raycast, render and marching cubes, as VoxelGrid is for the dense map.
//
// The pool grows when it fills (a new, larger last page; the contents are copied), in up to 4
// pages (the 4 slab bindings of tsdf_voxel.glsl). A page holds page_blocks() blocks: the largest
// power of two whose voxels fit one buffer on this device (maxStorageBufferRange and
// maxMemoryAllocationSize; 65536 blocks = 128 MiB of TSDF on lavapipe, 2^20 blocks = 2 GiB on
// devices with a 4 GiB range), or SparseDesc::page_blocks. The pool holds up to 4 pages,
// `max_blocks`, or what `device_budget_bytes` allows: with a budget the map never holds more
// device memory than it (a growth whose old and new buffers together would not fit goes through
// host memory). Slots [0, allocated) hold
// blocks; compact() removes blocks (the caller moves them to host memory) and write_blocks()
// appends blocks, each followed by the caller's rebuild of the hash and the neighbourhood;
// write_voxels() replaces the contents of allocated blocks in place.
// The hash table has a power of two of entries, at least 2^19 and twice the most blocks the pool
// may hold (so at most half full; counted in the budget), each with the key of the block claiming
// it during an allocation round (entry_keys).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

namespace vkf {

class Buffer;
class Context;

// No defaults of its own: the caller sets every field (vkfusion.maps.SparseTSDFVolume, from
// vkfusion/config.py); BlockMap rejects a voxel size, truncation, max weight or initial_blocks left 0.
struct SparseDesc {
    float voxel_size_m = 0.0f;
    float truncation_m = 0.0f;
    float max_weight = 0.0f;
    bool color = false;
    uint32_t max_blocks = 0;      // the most blocks the pool may hold; 0 = as many as 4 pages hold
    uint32_t initial_blocks = 0;  // pool capacity at construction and after reset (>= 1)
    uint32_t max_deferred = 0;    // the most requests a deferred list may hold; 0 = as many as a buffer holds
    uint64_t device_budget_bytes = 0;  // the most device memory the map may hold; 0 = no budget
    uint32_t page_blocks = 0;  // blocks per pool page, a power of two; 0 = as many as one buffer holds
};

// Host copies of blocks: keys (3 ints each), packed voxels and colours (512 each; colour empty
// without colour) and the frame each was last requested in.
struct BlockData {
    std::vector<int32_t> keys;
    std::vector<uint32_t> tsdf;
    std::vector<uint32_t> color;
    std::vector<uint32_t> last_frame;
};

// Counters of the last finished integration submission (shaders/include/block_stats.glsl).
struct IntegrationStats {
    uint32_t allocated = 0;      // blocks in the pool
    uint32_t visible = 0;        // blocks that submission integrated
    uint32_t new_blocks = 0;     // blocks it allocated
    uint32_t pool_full = 0;      // blocks it could not allocate: the pool was full
    uint32_t claims_full = 0;    // new blocks it dropped: the claims list (as long as the pool) was full
    uint32_t deferred_full = 0;  // requests it dropped: a deferred list was full
    uint32_t deferred_left = 0;  // requests still deferred after the last allocation round
    uint32_t view_listed = 0;    // of visible: stored blocks listed because the frame's free space reaches them
};

class BlockMap {
public:
    static constexpr uint32_t kBlockVoxels = 512;
    static constexpr uint32_t kMaxPages = 4;
    static constexpr uint32_t kMinTableEntries = 1u << 19;
    static constexpr uint32_t kNeighbors = 27;
    static constexpr uint32_t kStats = 16;
    static constexpr uint32_t kEmptyEntry = 0xffffffffu;
    static constexpr uint32_t kNoBlock = 0xffffffffu;

    // Throws std::invalid_argument for a non-positive voxel size, truncation or weight, a budget
    // below what the map needs for 1024 blocks, or a page size that is not a power of two or does
    // not fit one buffer.
    BlockMap(std::shared_ptr<Context> context, const SparseDesc& desc);
    ~BlockMap();

    const SparseDesc& desc() const { return desc_; }
    Context& context() const { return *context_; }
    uint32_t capacity() const { return capacity_; }
    // Pool pages in use (1..4): the kernels reading the pool are specialised on it
    // (TSDF_SLAB_COUNT of tsdf_voxel.glsl: one page needs no page selection per voxel).
    uint32_t page_count() const { return static_cast<uint32_t>(tsdf_pages_.size()); }
    // Blocks per page and log2 of its voxels (SLAB_SHIFT, constant_id 2 of tsdf_voxel.glsl).
    uint32_t page_blocks() const { return page_blocks_; }
    uint32_t page_shift() const { return page_shift_; }
    // Hash table entries (a power of two; the kernels take table_entries() - 1 as the mask).
    uint32_t table_entries() const { return table_entries_; }
    // Specialisation constants of the kernels reading the pool: page count, `flags` (constant_id
    // 1), page shift.
    std::vector<uint32_t> pool_constants(uint32_t flags = 0) const {
        return {std::max<uint32_t>(page_count(), 1), flags, page_shift_};
    }
    // The largest page (in blocks) one buffer holds on this device.
    static uint32_t device_page_blocks(const Context& context);
    // The most blocks the pool may ever hold (max_blocks, 4 pages, and the budget).
    uint32_t max_capacity() const;
    // Device bytes per pool slot (voxels, colour, key, neighbourhood, lists) and of the rest.
    uint64_t slot_bytes() const;
    uint64_t fixed_bytes() const;
    // Blocks allocated, as of the last finished integration or upload.
    uint32_t allocated() const { return allocated_; }
    // Bytes of device memory the map holds (pool, colour, hash, neighbourhood, lists).
    uint64_t memory_bytes() const;

    const Buffer& table() const { return *table_; }
    const Buffer& entry_keys() const { return *entry_keys_; }
    const Buffer& keys() const { return *keys_; }
    const Buffer& neighbors() const { return *neighbors_; }
    const Buffer& last_frame() const { return *last_frame_; }
    const Buffer& visible() const { return *visible_; }
    const Buffer& new_blocks() const { return *new_blocks_; }
    const Buffer& claims() const { return *claims_; }
    const Buffer& deferred(int list) const { return *deferred_[list]; }
    const Buffer& stats() const { return *stats_; }
    const Buffer& stats_readback() const { return *stats_readback_; }
    uint32_t deferred_capacity() const { return deferred_capacity_; }
    uint32_t claims_capacity() const { return capacity_; }
    // Four buffers for the four TSDF / colour bindings (absent pages repeat page 0, never accessed;
    // the TSDF pages stand in for colour when the map has none).
    std::vector<const Buffer*> tsdf_bindings() const;
    std::vector<const Buffer*> color_bindings() const;

    // Grows the pool (and the per-slot buffers) to hold at least `blocks` blocks, contents kept.
    // Returns false, changing nothing, when max_capacity() or the device's memory does not allow it.
    bool grow(uint32_t blocks);
    // Doubles the deferred lists (a list ran full), up to max_deferred; false when they cannot grow.
    bool grow_deferred();
    // Reads the counters of the last finished integration submission (stats_readback).
    IntegrationStats read_stats();
    // Empties the map (capacity back to initial_blocks); immediate.
    void clear();
    // Host copies of the blocks in `slots` (each < allocated()); waits once per 16384 blocks.
    BlockData download_blocks(const std::vector<uint32_t>& slots) const;
    // Per slot of [0, allocated()): the frame it was last requested in (waits).
    std::vector<uint32_t> download_last_frame() const;
    // Moves block `from` into slot `to` for each pair (every `to` < keep <= every `from`), empties
    // slots [keep, allocated()) and sets allocated() = keep; the hash and the neighbourhood are then
    // stale until the caller rebuilds them. Immediate.
    void compact(const std::vector<std::pair<uint32_t, uint32_t>>& moves, uint32_t keep);
    // Appends blocks at slots [allocated(), allocated() + n) (growing the pool; false, changing
    // nothing, when they do not fit), their last frame set to `frame`; the caller then links them.
    bool write_blocks(const BlockData& blocks, uint32_t frame);
    // Replaces the voxels (and colours) of the blocks in `slots` (each < allocated(), distinct;
    // 512 per block, in slot order); keys, hash and neighbourhood stay. Immediate.
    void write_voxels(const std::vector<uint32_t>& slots, const std::vector<uint32_t>& tsdf,
                      const std::vector<uint32_t>& color);

    // Host access (waits): the block coordinates of slots [0, allocated()) (3 ints each), their
    // packed voxels (512 per block, slot order) and colours; upload replaces the whole map.
    std::vector<int32_t> download_keys() const;
    std::vector<uint32_t> download_tsdf() const;
    std::vector<uint32_t> download_color() const;
    // keys: 3 ints per block; tsdf / color: 512 per block (color empty without colour). Throws
    // std::invalid_argument when the sizes disagree or the blocks do not fit max_capacity().
    // The hash and the neighbourhood are rebuilt by the caller (SparseTsdfVolume::record_rebuild).
    void upload(const std::vector<int32_t>& keys, const std::vector<uint32_t>& tsdf,
                const std::vector<uint32_t>& color);

private:
    std::shared_ptr<Context> context_;
    SparseDesc desc_;
    uint32_t page_blocks_ = 0;
    uint32_t page_shift_ = 0;
    uint32_t table_entries_ = kMinTableEntries;
    uint32_t capacity_ = 0;
    uint32_t allocated_ = 0;
    uint32_t deferred_capacity_ = 0;
    std::vector<std::shared_ptr<Buffer>> tsdf_pages_;
    std::vector<std::shared_ptr<Buffer>> color_pages_;
    std::shared_ptr<Buffer> table_, entry_keys_, keys_, neighbors_, last_frame_, visible_, new_blocks_, claims_;
    std::array<std::shared_ptr<Buffer>, 2> deferred_;
    std::shared_ptr<Buffer> stats_, stats_readback_;

    void allocate(uint32_t blocks);
    void upload_voxels(const std::vector<uint32_t>& slots, const std::vector<uint32_t>& tsdf,
                       const std::vector<uint32_t>& color);
    bool grow_in_place(uint32_t blocks);
    bool grow_through_host(uint32_t blocks);
    uint64_t growth_bytes(uint32_t blocks) const;
    void resize_pages(std::vector<std::shared_ptr<Buffer>>& pages, uint32_t blocks, uint32_t empty, const char* label);
    std::vector<const Buffer*> four(const std::vector<std::shared_ptr<Buffer>>& pages) const;
    uint32_t page_of(uint32_t slot) const { return slot / page_blocks_; }
    uint64_t voxel_offset(uint32_t slot) const { return uint64_t(slot % page_blocks_) * kBlockVoxels * 4; }
    uint32_t blocks_in_page(uint32_t capacity, uint32_t page) const;
    template <typename T>
    std::vector<T> download_pages(const std::vector<std::shared_ptr<Buffer>>& pages) const;
};

}  // namespace vkf
