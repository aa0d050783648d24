#include "block_map.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <string>

#include "buffer.hpp"
#include "context.hpp"
#include "error.hpp"
#include "voxel_grid.hpp"

namespace vkf {
namespace {

constexpr uint32_t kStatUsed = 0;       // mirrors shaders/include/block_stats.glsl
constexpr uint32_t kStatVisible = 1;
constexpr uint32_t kStatDeferredB = 4;  // the list the last allocation round writes
constexpr uint32_t kStatNew = 5;
constexpr uint32_t kStatPoolFull = 6;
constexpr uint32_t kStatClaimsFull = 7;
constexpr uint32_t kStatDeferredFull = 8;
constexpr uint32_t kStatViewListed = 10;
constexpr uint32_t kInitialDeferred = 65536;
constexpr uint64_t kKeyBytes = 16;  // ivec4 per slot
constexpr uint32_t kMinBudgetBlocks = 1024;  // a budget must hold at least this many blocks
constexpr uint32_t kTransferBlocks = 16384;  // blocks per staging copy (32 MiB of voxels)

void validate(const SparseDesc& d) {
    if (!(d.voxel_size_m > 0.0f) || !std::isfinite(d.voxel_size_m))
        throw std::invalid_argument("voxel_size_m must be a positive finite number of metres");
    if (!(d.truncation_m > 0.0f) || !std::isfinite(d.truncation_m))
        throw std::invalid_argument("truncation_m must be a positive finite number of metres");
    if (!(d.max_weight > 0.0f) || !std::isfinite(d.max_weight))
        throw std::invalid_argument("max_weight must be positive and finite");
    if (d.initial_blocks == 0) throw std::invalid_argument("initial_blocks must be >= 1");
}

// Appends the copy of `count` consecutive units from src_offset to dst_offset, merged into the
// last region when both ends continue it (few regions: the validation layer checks them pairwise).
void add_region(std::vector<VkBufferCopy>& regions, uint64_t src_offset, uint64_t dst_offset, uint64_t bytes) {
    if (!regions.empty()) {
        VkBufferCopy& last = regions.back();
        if (last.srcOffset + last.size == src_offset && last.dstOffset + last.size == dst_offset) {
            last.size += bytes;
            return;
        }
    }
    regions.push_back({src_offset, dst_offset, bytes});
}

std::shared_ptr<Buffer> device(const std::shared_ptr<Context>& c, uint64_t bytes, const std::string& label) {
    return std::make_shared<Buffer>(c, std::max<uint64_t>(bytes, 16), MemoryKind::Device, label);
}

// Orders the one-off commands after all earlier work on the queue.
void after_earlier_work(VkCommandBuffer cmd) {
    VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    b.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    b.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &b, 0,
                         nullptr, 0, nullptr);
}

void fill_then_copy(VkCommandBuffer cmd, const Buffer& dst, uint32_t value, const Buffer* src, uint64_t bytes) {
    vkCmdFillBuffer(cmd, dst.handle(), 0, VK_WHOLE_SIZE, value);
    if (!src || bytes == 0) return;
    VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    b.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    b.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &b, 0, nullptr, 0,
                         nullptr);
    VkBufferCopy region{0, 0, bytes};
    vkCmdCopyBuffer(cmd, src->handle(), dst.handle(), 1, &region);
}

uint32_t log2_exact(uint32_t v) {
    uint32_t shift = 0;
    while ((1u << shift) < v) ++shift;
    return shift;
}

}  // namespace

uint32_t BlockMap::device_page_blocks(const Context& context) {
    const DeviceInfo& d = context.selected();
    uint64_t bytes = d.max_storage_buffer_range;
    if (d.max_memory_allocation_size) bytes = std::min(bytes, d.max_memory_allocation_size);
    uint64_t blocks = bytes / (uint64_t(kBlockVoxels) * 4);
    uint32_t page = 1;
    while (uint64_t(page) * 2 <= blocks) page *= 2;
    return page;
}

uint32_t BlockMap::blocks_in_page(uint32_t capacity, uint32_t page) const {
    uint64_t first = uint64_t(page) * page_blocks_;
    return capacity > first ? static_cast<uint32_t>(std::min<uint64_t>(page_blocks_, capacity - first)) : 0;
}

BlockMap::BlockMap(std::shared_ptr<Context> context, const SparseDesc& desc)
    : context_(std::move(context)), desc_(desc) {
    validate(desc_);
    const uint32_t largest = device_page_blocks(*context_);
    page_blocks_ = desc_.page_blocks ? desc_.page_blocks : largest;
    if ((page_blocks_ & (page_blocks_ - 1)) != 0 || page_blocks_ > largest)
        throw std::invalid_argument("page_blocks must be a power of two of at most " + std::to_string(largest) +
                                    " blocks (one buffer on this device), not " + std::to_string(page_blocks_));
    page_shift_ = log2_exact(page_blocks_ * kBlockVoxels);
    // At most half full at max_capacity(), which the table's own bytes lower: one step settles it.
    const uint32_t table = 1u << log2_exact(std::max(kMinTableEntries, 2 * max_capacity()));
    table_entries_ = std::max(table_entries_, table);
    deferred_capacity_ = desc_.max_deferred ? std::min(kInitialDeferred, desc_.max_deferred) : kInitialDeferred;
    const uint32_t least = desc_.max_blocks ? std::min(kMinBudgetBlocks, desc_.max_blocks) : kMinBudgetBlocks;
    if (desc_.device_budget_bytes && max_capacity() < least) {
        uint64_t need = fixed_bytes() + uint64_t(kMinBudgetBlocks) * slot_bytes();
        auto mib = [](uint64_t bytes) {
            std::ostringstream text;
            text << std::fixed << std::setprecision(1) << double(bytes) / double(1u << 20) << " MiB";
            return text.str();
        };
        throw std::invalid_argument("a device budget of " + mib(desc_.device_budget_bytes) + " is below the " +
                                    mib(need) + " the map needs for " + std::to_string(kMinBudgetBlocks) +
                                    " blocks");
    }
    allocate(std::min(desc_.initial_blocks, max_capacity()));
}

BlockMap::~BlockMap() = default;

uint32_t BlockMap::max_capacity() const {
    uint64_t cap = uint64_t(kMaxPages) * page_blocks_;
    if (desc_.max_blocks) cap = std::min<uint64_t>(cap, desc_.max_blocks);
    if (desc_.device_budget_bytes) {
        uint64_t fixed = fixed_bytes();
        cap = std::min<uint64_t>(cap, desc_.device_budget_bytes > fixed ? (desc_.device_budget_bytes - fixed) / slot_bytes() : 0);
    }
    return static_cast<uint32_t>(cap);
}

uint64_t BlockMap::slot_bytes() const {
    // pool (+ colour), key, neighbourhood, last frame, visible, new, claim
    return uint64_t(kBlockVoxels) * 4 * (desc_.color ? 2 : 1) + kKeyBytes + kNeighbors * 4 + 3 * 4 + 16;
}

uint64_t BlockMap::fixed_bytes() const {
    // hash table and entry keys, the two deferred lists at their first size, stats and readback
    uint32_t deferred = desc_.max_deferred ? std::min(kInitialDeferred, desc_.max_deferred) : kInitialDeferred;
    return uint64_t(table_entries_) * (4 + kKeyBytes) + 2 * uint64_t(deferred) * 16 + 2 * kStats * 4;
}

uint64_t BlockMap::memory_bytes() const {
    uint64_t total = 0;
    for (const auto& p : tsdf_pages_) total += p->size();
    for (const auto& p : color_pages_) total += p->size();
    for (const auto& b : {table_, entry_keys_, keys_, neighbors_, last_frame_, visible_, new_blocks_, claims_, deferred_[0],
                          deferred_[1], stats_, stats_readback_})
        total += b->size();
    return total;
}

std::vector<const Buffer*> BlockMap::four(const std::vector<std::shared_ptr<Buffer>>& pages) const {
    std::vector<const Buffer*> out;
    for (uint32_t p = 0; p < kMaxPages; ++p) out.push_back(p < pages.size() ? pages[p].get() : pages[0].get());
    return out;
}

std::vector<const Buffer*> BlockMap::tsdf_bindings() const { return four(tsdf_pages_); }

std::vector<const Buffer*> BlockMap::color_bindings() const { return four(desc_.color ? color_pages_ : tsdf_pages_); }

void BlockMap::resize_pages(std::vector<std::shared_ptr<Buffer>>& pages, uint32_t blocks, uint32_t empty,
                            const char* label) {
    std::vector<std::shared_ptr<Buffer>> grown;
    std::vector<std::function<void(VkCommandBuffer)>> copies;
    for (uint32_t p = 0; p < kMaxPages; ++p) {
        uint32_t n = blocks_in_page(blocks, p);
        if (n == 0) break;
        const Buffer* old = p < pages.size() ? pages[p].get() : nullptr;
        if (old && old->size() == uint64_t(n) * kBlockVoxels * 4) {
            grown.push_back(pages[p]);
            continue;
        }
        auto page = device(context_, uint64_t(n) * kBlockVoxels * 4, std::string(label) + " page " + std::to_string(p));
        grown.push_back(page);
        copies.push_back([page, old, empty](VkCommandBuffer cmd) {
            fill_then_copy(cmd, *page, empty, old, old ? old->size() : 0);
        });
    }
    context_->run_now([&](VkCommandBuffer cmd) {
        after_earlier_work(cmd);
        for (auto& c : copies) c(cmd);
    });
    pages = std::move(grown);
}

void BlockMap::allocate(uint32_t blocks) {
    tsdf_pages_.clear();
    color_pages_.clear();
    resize_pages(tsdf_pages_, blocks, VoxelGrid::kEmptyVoxel, "sparse tsdf");
    if (desc_.color) resize_pages(color_pages_, blocks, VoxelGrid::kEmptyColor, "sparse colour");
    capacity_ = blocks;
    allocated_ = 0;
    deferred_capacity_ = desc_.max_deferred ? std::min(kInitialDeferred, desc_.max_deferred) : kInitialDeferred;
    table_ = device(context_, uint64_t(table_entries_) * 4, "block hash table");
    entry_keys_ = device(context_, uint64_t(table_entries_) * kKeyBytes, "block hash entry keys");
    keys_ = device(context_, uint64_t(blocks) * kKeyBytes, "block keys");
    neighbors_ = device(context_, uint64_t(blocks) * kNeighbors * 4, "block neighbours");
    last_frame_ = device(context_, uint64_t(blocks) * 4, "block last frame");
    visible_ = device(context_, uint64_t(blocks) * 4, "visible blocks");
    new_blocks_ = device(context_, uint64_t(blocks) * 4, "new blocks");
    claims_ = device(context_, uint64_t(blocks) * 16, "block claims");
    for (auto& d : deferred_) d = device(context_, uint64_t(deferred_capacity_) * 16, "deferred block requests");
    stats_ = device(context_, kStats * 4, "block stats");
    stats_readback_ = std::make_shared<Buffer>(context_, kStats * 4, MemoryKind::Readback, "block stats readback");
    context_->run_now([&](VkCommandBuffer cmd) {
        vkCmdFillBuffer(cmd, table_->handle(), 0, VK_WHOLE_SIZE, kEmptyEntry);
        vkCmdFillBuffer(cmd, neighbors_->handle(), 0, VK_WHOLE_SIZE, kNoBlock);
        for (const auto& b : {keys_, last_frame_, stats_, stats_readback_})
            vkCmdFillBuffer(cmd, b->handle(), 0, VK_WHOLE_SIZE, 0);
    });
}

uint64_t BlockMap::growth_bytes(uint32_t blocks) const {
    uint64_t bytes = uint64_t(blocks) * (slot_bytes() - uint64_t(kBlockVoxels) * 4 * (desc_.color ? 2 : 1));
    for (uint32_t p = 0; p < kMaxPages; ++p) {
        uint32_t n = blocks_in_page(blocks, p);
        if (n == 0) break;
        if (p < tsdf_pages_.size() && tsdf_pages_[p]->size() == uint64_t(n) * kBlockVoxels * 4) continue;
        bytes += uint64_t(n) * kBlockVoxels * 4 * (desc_.color ? 2 : 1);
    }
    return bytes;
}

bool BlockMap::grow(uint32_t blocks) {
    if (blocks <= capacity_) return true;
    if (blocks > max_capacity()) return false;
    if (desc_.device_budget_bytes && memory_bytes() + growth_bytes(blocks) > desc_.device_budget_bytes)
        return grow_through_host(blocks);
    return grow_in_place(blocks);
}

bool BlockMap::grow_through_host(uint32_t blocks) {
    // Old and new buffers would not fit the budget together: the blocks wait in host memory while
    // the pool is re-created.
    const uint32_t old_capacity = capacity_, n = allocated_;
    std::vector<uint32_t> slots(n);
    for (uint32_t i = 0; i < n; ++i) slots[i] = i;
    BlockData saved = download_blocks(slots);
    std::vector<uint32_t> neighbors(uint64_t(n) * kNeighbors);
    if (n) neighbors_->download(neighbors.data(), neighbors.size() * 4);
    tsdf_pages_.clear();
    color_pages_.clear();
    for (auto* b : {&keys_, &neighbors_, &last_frame_, &visible_, &new_blocks_, &claims_}) b->reset();
    capacity_ = 0;
    bool grown = grow_in_place(blocks) || grow_in_place(old_capacity);
    if (!grown) throw std::runtime_error("the sparse map could not re-create its pool of " +
                                         std::to_string(old_capacity) + " blocks");
    allocated_ = 0;
    write_blocks(saved, 0);
    allocated_ = n;
    if (n) neighbors_->upload(neighbors.data(), neighbors.size() * 4);
    std::vector<uint32_t> frames = saved.last_frame;
    if (n) last_frame_->upload(frames.data(), frames.size() * 4);
    return capacity_ >= blocks;
}

bool BlockMap::grow_in_place(uint32_t blocks) {
    try {
        std::vector<std::shared_ptr<Buffer>> tsdf = tsdf_pages_, color = color_pages_;
        resize_pages(tsdf, blocks, VoxelGrid::kEmptyVoxel, "sparse tsdf");
        if (desc_.color) resize_pages(color, blocks, VoxelGrid::kEmptyColor, "sparse colour");
        auto keys = device(context_, uint64_t(blocks) * kKeyBytes, "block keys");
        auto neighbors = device(context_, uint64_t(blocks) * kNeighbors * 4, "block neighbours");
        auto last_frame = device(context_, uint64_t(blocks) * 4, "block last frame");
        auto visible = device(context_, uint64_t(blocks) * 4, "visible blocks");
        auto new_blocks = device(context_, uint64_t(blocks) * 4, "new blocks");
        auto claims = device(context_, uint64_t(blocks) * 16, "block claims");
        context_->run_now([&](VkCommandBuffer cmd) {
            after_earlier_work(cmd);
            fill_then_copy(cmd, *keys, 0, keys_.get(), uint64_t(capacity_) * kKeyBytes);
            fill_then_copy(cmd, *neighbors, kNoBlock, neighbors_.get(), uint64_t(capacity_) * kNeighbors * 4);
            fill_then_copy(cmd, *last_frame, 0, last_frame_.get(), uint64_t(capacity_) * 4);
        });
        tsdf_pages_ = std::move(tsdf);
        color_pages_ = std::move(color);
        keys_ = keys;
        neighbors_ = neighbors;
        last_frame_ = last_frame;
        visible_ = visible;
        new_blocks_ = new_blocks;
        claims_ = claims;
        capacity_ = blocks;
        return true;
    } catch (const VulkanError& e) {
        if (e.result() != VK_ERROR_OUT_OF_DEVICE_MEMORY && e.result() != VK_ERROR_OUT_OF_HOST_MEMORY) throw;
        return false;
    } catch (const std::invalid_argument&) {  // larger than a memory heap
        return false;
    }
}

bool BlockMap::grow_deferred() {
    uint64_t entries = uint64_t(deferred_capacity_) * 2;
    if (desc_.max_deferred) entries = std::min<uint64_t>(entries, desc_.max_deferred);
    if (entries <= deferred_capacity_ || entries * 16 > context_->limits().maxStorageBufferRange) return false;
    if (desc_.device_budget_bytes && memory_bytes() + 2 * entries * 16 > desc_.device_budget_bytes) return false;
    try {
        std::array<std::shared_ptr<Buffer>, 2> lists;
        for (auto& d : lists) d = device(context_, entries * 16, "deferred block requests");
        deferred_ = lists;
        deferred_capacity_ = static_cast<uint32_t>(entries);
        return true;
    } catch (const VulkanError& e) {
        if (e.result() != VK_ERROR_OUT_OF_DEVICE_MEMORY && e.result() != VK_ERROR_OUT_OF_HOST_MEMORY) throw;
        return false;
    }
}

IntegrationStats BlockMap::read_stats() {
    uint32_t s[kStats];
    stats_readback_->download(s, sizeof(s));
    IntegrationStats out;
    out.allocated = std::min(s[kStatUsed], capacity_);
    out.visible = s[kStatVisible];
    out.new_blocks = s[kStatNew];
    out.pool_full = s[kStatPoolFull];
    out.claims_full = s[kStatClaimsFull];
    out.deferred_full = s[kStatDeferredFull];
    out.deferred_left = s[kStatDeferredB];
    out.view_listed = s[kStatViewListed];
    allocated_ = out.allocated;
    return out;
}

void BlockMap::clear() {
    const uint32_t initial = std::min(desc_.initial_blocks, max_capacity());
    if (capacity_ != initial) {
        allocate(initial);
        return;
    }
    context_->run_now([&](VkCommandBuffer cmd) {  // same capacity: empty the buffers in place
        after_earlier_work(cmd);
        for (const auto& p : tsdf_pages_) vkCmdFillBuffer(cmd, p->handle(), 0, VK_WHOLE_SIZE, VoxelGrid::kEmptyVoxel);
        for (const auto& p : color_pages_) vkCmdFillBuffer(cmd, p->handle(), 0, VK_WHOLE_SIZE, VoxelGrid::kEmptyColor);
        vkCmdFillBuffer(cmd, table_->handle(), 0, VK_WHOLE_SIZE, kEmptyEntry);
        vkCmdFillBuffer(cmd, neighbors_->handle(), 0, VK_WHOLE_SIZE, kNoBlock);
        for (const auto& b : {keys_, last_frame_, stats_, stats_readback_})
            vkCmdFillBuffer(cmd, b->handle(), 0, VK_WHOLE_SIZE, 0);
    });
    allocated_ = 0;
}

BlockData BlockMap::download_blocks(const std::vector<uint32_t>& slots) const {
    for (uint32_t s : slots)
        if (s >= allocated_) throw std::invalid_argument("slot " + std::to_string(s) + " is not allocated");
    const uint64_t voxel_bytes = uint64_t(kBlockVoxels) * 4;
    BlockData out;
    out.keys.resize(slots.size() * 3);
    out.tsdf.resize(slots.size() * kBlockVoxels);
    if (desc_.color) out.color.resize(slots.size() * kBlockVoxels);
    out.last_frame.resize(slots.size());
    const uint32_t batch = static_cast<uint32_t>(std::min<size_t>(kTransferBlocks, std::max<size_t>(slots.size(), 1)));
    Buffer tsdf(context_, batch * voxel_bytes, MemoryKind::Readback, "block download voxels");
    std::unique_ptr<Buffer> color;
    if (desc_.color) color = std::make_unique<Buffer>(context_, batch * voxel_bytes, MemoryKind::Readback, "block download colour");
    Buffer small(context_, uint64_t(batch) * (kKeyBytes + 4), MemoryKind::Readback, "block download keys");
    std::vector<int32_t> keys(uint64_t(batch) * 4);
    for (size_t first = 0; first < slots.size(); first += batch) {
        const size_t n = std::min<size_t>(batch, slots.size() - first);
        context_->run_now([&](VkCommandBuffer cmd) {
            after_earlier_work(cmd);
            std::vector<std::vector<VkBufferCopy>> voxels(kMaxPages);
            std::vector<VkBufferCopy> key_regions, frame_regions;
            for (size_t i = 0; i < n; ++i) {
                uint32_t s = slots[first + i];
                add_region(voxels[page_of(s)], voxel_offset(s), i * voxel_bytes, voxel_bytes);
                add_region(key_regions, s * kKeyBytes, i * kKeyBytes, kKeyBytes);
                add_region(frame_regions, s * 4ull, uint64_t(batch) * kKeyBytes + i * 4, 4);
            }
            for (uint32_t p = 0; p < kMaxPages; ++p) {
                if (voxels[p].empty()) continue;
                vkCmdCopyBuffer(cmd, tsdf_pages_[p]->handle(), tsdf.handle(), uint32_t(voxels[p].size()), voxels[p].data());
                if (color)
                    vkCmdCopyBuffer(cmd, color_pages_[p]->handle(), color->handle(), uint32_t(voxels[p].size()),
                                    voxels[p].data());
            }
            vkCmdCopyBuffer(cmd, keys_->handle(), small.handle(), uint32_t(key_regions.size()), key_regions.data());
            vkCmdCopyBuffer(cmd, last_frame_->handle(), small.handle(), uint32_t(frame_regions.size()),
                            frame_regions.data());
        });
        tsdf.download(out.tsdf.data() + first * kBlockVoxels, n * voxel_bytes);
        if (color) color->download(out.color.data() + first * kBlockVoxels, n * voxel_bytes);
        small.download(keys.data(), n * kKeyBytes);
        small.download(out.last_frame.data() + first, n * 4, uint64_t(batch) * kKeyBytes);
        for (size_t i = 0; i < n; ++i)
            for (int a = 0; a < 3; ++a) out.keys[3 * (first + i) + a] = keys[4 * i + a];
    }
    return out;
}

std::vector<uint32_t> BlockMap::download_last_frame() const {
    std::vector<uint32_t> out(allocated_);
    if (allocated_) last_frame_->download(out.data(), out.size() * 4);
    return out;
}

void BlockMap::compact(const std::vector<std::pair<uint32_t, uint32_t>>& moves, uint32_t keep) {
    if (keep > allocated_) throw std::invalid_argument("compact: keep exceeds the allocated blocks");
    for (const auto& [from, to] : moves)
        if (from < keep || from >= allocated_ || to >= keep)
            throw std::invalid_argument("compact: a move must take a slot >= keep into a slot < keep");
    const uint64_t voxel_bytes = uint64_t(kBlockVoxels) * 4;
    context_->run_now([&](VkCommandBuffer cmd) {
        after_earlier_work(cmd);
        // (source page, destination page) -> regions; the ranges of one copy never overlap
        std::vector<std::vector<VkBufferCopy>> voxels(kMaxPages * kMaxPages);
        std::vector<VkBufferCopy> key_regions, frame_regions;
        for (const auto& [from, to] : moves) {
            add_region(voxels[page_of(from) * kMaxPages + page_of(to)], voxel_offset(from), voxel_offset(to), voxel_bytes);
            add_region(key_regions, from * kKeyBytes, to * kKeyBytes, kKeyBytes);
            add_region(frame_regions, from * 4ull, to * 4ull, 4);
        }
        for (uint32_t i = 0; i < voxels.size(); ++i) {
            if (voxels[i].empty()) continue;
            uint32_t src = i / kMaxPages, dst = i % kMaxPages, n = uint32_t(voxels[i].size());
            vkCmdCopyBuffer(cmd, tsdf_pages_[src]->handle(), tsdf_pages_[dst]->handle(), n, voxels[i].data());
            if (desc_.color)
                vkCmdCopyBuffer(cmd, color_pages_[src]->handle(), color_pages_[dst]->handle(), n, voxels[i].data());
        }
        if (!moves.empty()) {
            vkCmdCopyBuffer(cmd, keys_->handle(), keys_->handle(), uint32_t(key_regions.size()), key_regions.data());
            vkCmdCopyBuffer(cmd, last_frame_->handle(), last_frame_->handle(), uint32_t(frame_regions.size()),
                            frame_regions.data());
        }
        VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
        b.srcAccessMask = VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
        b.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
        vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &b, 0, nullptr,
                             0, nullptr);
        for (uint32_t s = keep; s < allocated_;) {  // the vacated slots read as never observed again
            uint32_t p = page_of(s), end = std::min(allocated_, (p + 1) * page_blocks_);
            uint64_t offset = voxel_offset(s), bytes = uint64_t(end - s) * voxel_bytes;
            vkCmdFillBuffer(cmd, tsdf_pages_[p]->handle(), offset, bytes, VoxelGrid::kEmptyVoxel);
            if (desc_.color) vkCmdFillBuffer(cmd, color_pages_[p]->handle(), offset, bytes, VoxelGrid::kEmptyColor);
            s = end;
        }
        if (keep < allocated_)
            vkCmdFillBuffer(cmd, last_frame_->handle(), keep * 4ull, uint64_t(allocated_ - keep) * 4, 0);
    });
    allocated_ = keep;
}

bool BlockMap::write_blocks(const BlockData& blocks, uint32_t frame) {
    const size_t n = blocks.keys.size() / 3;
    if (blocks.keys.size() % 3 != 0 || blocks.tsdf.size() != n * kBlockVoxels ||
        (desc_.color ? blocks.color.size() != blocks.tsdf.size() : !blocks.color.empty()))
        throw std::invalid_argument("write_blocks: keys, voxels and colours disagree");
    if (uint64_t(allocated_) + n > max_capacity() || !grow(allocated_ + static_cast<uint32_t>(n))) return false;
    std::vector<uint32_t> slots(n);
    for (size_t i = 0; i < n; ++i) slots[i] = allocated_ + static_cast<uint32_t>(i);
    upload_voxels(slots, blocks.tsdf, blocks.color);
    const uint32_t batch = static_cast<uint32_t>(std::min<size_t>(kTransferBlocks, std::max<size_t>(n, 1)));
    Buffer keys(context_, uint64_t(batch) * kKeyBytes, MemoryKind::Upload, "block upload keys");
    std::vector<int32_t> padded(uint64_t(batch) * 4, 0);
    for (size_t first = 0; first < n; first += batch) {
        const size_t count = std::min<size_t>(batch, n - first);
        for (size_t i = 0; i < count; ++i)
            for (int a = 0; a < 3; ++a) padded[4 * i + a] = blocks.keys[3 * (first + i) + a];
        keys.upload(padded.data(), count * kKeyBytes);
        const uint32_t base = allocated_ + static_cast<uint32_t>(first);
        context_->run_now([&](VkCommandBuffer cmd) {
            after_earlier_work(cmd);
            VkBufferCopy k{0, base * kKeyBytes, count * kKeyBytes};
            vkCmdCopyBuffer(cmd, keys.handle(), keys_->handle(), 1, &k);
            vkCmdFillBuffer(cmd, last_frame_->handle(), base * 4ull, count * 4, frame);
        });
    }
    allocated_ += static_cast<uint32_t>(n);
    return true;
}

void BlockMap::write_voxels(const std::vector<uint32_t>& slots, const std::vector<uint32_t>& tsdf,
                            const std::vector<uint32_t>& color) {
    if (tsdf.size() != slots.size() * kBlockVoxels || (desc_.color ? color.size() != tsdf.size() : !color.empty()))
        throw std::invalid_argument("write_voxels: slots, voxels and colours disagree");
    for (uint32_t s : slots)
        if (s >= allocated_) throw std::invalid_argument("write_voxels: slots must be allocated slots");
    upload_voxels(slots, tsdf, color);
}

void BlockMap::upload_voxels(const std::vector<uint32_t>& slots, const std::vector<uint32_t>& tsdf,
                             const std::vector<uint32_t>& color) {
    const size_t n = slots.size();
    const uint64_t voxel_bytes = uint64_t(kBlockVoxels) * 4;
    const uint32_t batch = static_cast<uint32_t>(std::min<size_t>(kTransferBlocks, std::max<size_t>(n, 1)));
    Buffer tsdf_stage(context_, batch * voxel_bytes, MemoryKind::Upload, "block upload voxels");
    std::unique_ptr<Buffer> color_stage;
    if (desc_.color) color_stage = std::make_unique<Buffer>(context_, batch * voxel_bytes, MemoryKind::Upload, "block upload colour");
    for (size_t first = 0; first < n; first += batch) {
        const size_t count = std::min<size_t>(batch, n - first);
        tsdf_stage.upload(tsdf.data() + first * kBlockVoxels, count * voxel_bytes);
        if (color_stage) color_stage->upload(color.data() + first * kBlockVoxels, count * voxel_bytes);
        context_->run_now([&](VkCommandBuffer cmd) {
            after_earlier_work(cmd);
            std::vector<std::vector<VkBufferCopy>> voxels(kMaxPages);
            for (size_t i = 0; i < count; ++i) {
                uint32_t s = slots[first + i];
                add_region(voxels[page_of(s)], i * voxel_bytes, voxel_offset(s), voxel_bytes);
            }
            for (uint32_t p = 0; p < kMaxPages; ++p) {
                if (voxels[p].empty()) continue;
                vkCmdCopyBuffer(cmd, tsdf_stage.handle(), tsdf_pages_[p]->handle(), uint32_t(voxels[p].size()),
                                voxels[p].data());
                if (color_stage)
                    vkCmdCopyBuffer(cmd, color_stage->handle(), color_pages_[p]->handle(), uint32_t(voxels[p].size()),
                                    voxels[p].data());
            }
        });
    }
}

template <typename T>
std::vector<T> BlockMap::download_pages(const std::vector<std::shared_ptr<Buffer>>& pages) const {
    std::vector<T> out(uint64_t(allocated_) * kBlockVoxels);
    uint64_t done = 0;
    for (const auto& page : pages) {
        uint64_t n = std::min<uint64_t>(page->size() / 4, out.size() - done);
        if (n == 0) break;
        page->download(out.data() + done, n * 4);
        done += n;
    }
    return out;
}

std::vector<int32_t> BlockMap::download_keys() const {
    std::vector<int32_t> padded(uint64_t(allocated_) * 4), out(uint64_t(allocated_) * 3);
    if (allocated_) keys_->download(padded.data(), padded.size() * 4);
    for (uint64_t i = 0; i < allocated_; ++i)
        for (int a = 0; a < 3; ++a) out[3 * i + a] = padded[4 * i + a];
    return out;
}

std::vector<uint32_t> BlockMap::download_tsdf() const { return download_pages<uint32_t>(tsdf_pages_); }

std::vector<uint32_t> BlockMap::download_color() const {
    if (!desc_.color) throw std::invalid_argument("this map has no colour");
    return download_pages<uint32_t>(color_pages_);
}

void BlockMap::upload(const std::vector<int32_t>& keys, const std::vector<uint32_t>& tsdf,
                      const std::vector<uint32_t>& color) {
    if (keys.size() % 3 != 0) throw std::invalid_argument("keys must hold 3 ints per block");
    uint64_t n = keys.size() / 3;
    if (tsdf.size() != n * kBlockVoxels) throw std::invalid_argument("tsdf must hold 512 voxels per block");
    if (desc_.color ? color.size() != tsdf.size() : !color.empty())
        throw std::invalid_argument(desc_.color ? "color must hold 512 voxels per block" : "this map has no colour");
    if (n > max_capacity())
        throw std::invalid_argument(std::to_string(n) + " blocks exceed the map's capacity of " +
                                    std::to_string(max_capacity()));
    clear();
    if (!grow(std::max<uint32_t>(static_cast<uint32_t>(n), capacity_)))
        throw std::invalid_argument("the device has no memory for " + std::to_string(n) + " blocks");
    std::vector<int32_t> padded(n * 4, 0);
    for (uint64_t i = 0; i < n; ++i)
        for (int a = 0; a < 3; ++a) padded[4 * i + a] = keys[3 * i + a];
    if (n) keys_->upload(padded.data(), padded.size() * 4);
    auto upload_pages = [&](std::vector<std::shared_ptr<Buffer>>& pages, const std::vector<uint32_t>& voxels) {
        uint64_t done = 0;
        for (auto& page : pages) {
            uint64_t count = std::min<uint64_t>(page->size() / 4, voxels.size() - done);
            if (count == 0) break;
            page->upload(voxels.data() + done, count * 4);
            done += count;
        }
    };
    upload_pages(tsdf_pages_, tsdf);
    if (desc_.color) upload_pages(color_pages_, color);
    uint32_t s[kStats] = {};
    s[kStatUsed] = static_cast<uint32_t>(n);
    stats_->upload(s, sizeof(s));
    allocated_ = static_cast<uint32_t>(n);
}

}  // namespace vkf
