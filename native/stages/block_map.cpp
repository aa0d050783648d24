#include "block_map.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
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
constexpr uint32_t kInitialDeferred = 65536;
constexpr uint64_t kKeyBytes = 16;  // ivec4 per slot

void validate(const SparseDesc& d) {
    if (!(d.voxel_size_m > 0.0f) || !std::isfinite(d.voxel_size_m))
        throw std::invalid_argument("voxel_size_m must be a positive finite number of metres");
    if (!(d.truncation_m > 0.0f) || !std::isfinite(d.truncation_m))
        throw std::invalid_argument("truncation_m must be a positive finite number of metres");
    if (!(d.max_weight > 0.0f) || !std::isfinite(d.max_weight))
        throw std::invalid_argument("max_weight must be positive and finite");
    if (d.initial_blocks == 0) throw std::invalid_argument("initial_blocks must be >= 1");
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

uint32_t page_blocks(uint32_t capacity, uint32_t page) {
    uint64_t first = uint64_t(page) * BlockMap::kPageBlocks;
    return capacity > first ? static_cast<uint32_t>(std::min<uint64_t>(BlockMap::kPageBlocks, capacity - first)) : 0;
}

}  // namespace

BlockMap::BlockMap(std::shared_ptr<Context> context, const SparseDesc& desc)
    : context_(std::move(context)), desc_(desc) {
    validate(desc_);
    allocate(std::min(desc_.initial_blocks, max_capacity()));
}

BlockMap::~BlockMap() = default;

uint32_t BlockMap::max_capacity() const {
    uint32_t pages = kMaxPages * kPageBlocks;
    return desc_.max_blocks ? std::min(desc_.max_blocks, pages) : pages;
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
        uint32_t n = page_blocks(blocks, p);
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
    table_ = device(context_, uint64_t(kTableEntries) * 4, "block hash table");
    entry_keys_ = device(context_, uint64_t(kTableEntries) * kKeyBytes, "block hash entry keys");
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

bool BlockMap::grow(uint32_t blocks) {
    if (blocks <= capacity_) return true;
    if (blocks > max_capacity()) return false;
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
    allocated_ = out.allocated;
    return out;
}

void BlockMap::clear() { allocate(std::min(desc_.initial_blocks, max_capacity())); }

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
