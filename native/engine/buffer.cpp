#include "buffer.hpp"

#include <cstring>
#include <stdexcept>

#include "context.hpp"
#include "error.hpp"

namespace vkf {
namespace {

std::string mib(uint64_t bytes) { return std::to_string(bytes / (1024.0 * 1024.0)).substr(0, 8) + " MiB"; }

void check_limits(const Context& context, uint64_t size, const std::string& label) {
    const DeviceInfo& d = context.selected();
    std::string name = label.empty() ? "buffer" : "buffer '" + label + "'";
    if (size == 0) throw std::invalid_argument(name + ": size must be > 0 bytes");
    if (size > d.max_storage_buffer_range)
        throw std::invalid_argument(name + " of " + std::to_string(size) + " bytes (" + mib(size) +
                                    ") exceeds maxStorageBufferRange " + std::to_string(d.max_storage_buffer_range) +
                                    " bytes of " + d.name + "; split it into smaller buffers");
    if (d.max_memory_allocation_size && size > d.max_memory_allocation_size)
        throw std::invalid_argument(name + " of " + std::to_string(size) + " bytes exceeds maxMemoryAllocationSize " +
                                    std::to_string(d.max_memory_allocation_size) + " of " + d.name);
}

struct Staging {
    VkDevice device;
    VkBuffer buffer = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    void* mapped = nullptr;
    Staging(const Context& context, uint64_t size) : device(context.device()) {
        VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
        info.size = size;
        info.usage = VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
        VKF_CHECK(vkCreateBuffer(device, &info, nullptr, &buffer));
        VkMemoryRequirements req{};
        vkGetBufferMemoryRequirements(device, buffer, &req);
        VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
        alloc.allocationSize = req.size;
        alloc.memoryTypeIndex = context.find_memory_type(
            req.memoryTypeBits, VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT,
            VK_MEMORY_PROPERTY_HOST_CACHED_BIT);
        VKF_CHECK(vkAllocateMemory(device, &alloc, nullptr, &memory));
        VKF_CHECK(vkBindBufferMemory(device, buffer, memory, 0));
        VKF_CHECK(vkMapMemory(device, memory, 0, VK_WHOLE_SIZE, 0, &mapped));
    }
    ~Staging() {
        if (memory) vkFreeMemory(device, memory, nullptr);
        if (buffer) vkDestroyBuffer(device, buffer, nullptr);
    }
};

}  // namespace

Buffer::Buffer(std::shared_ptr<Context> context, uint64_t size_bytes, MemoryKind kind, std::string label)
    : context_(std::move(context)), size_(size_bytes), kind_(kind), label_(std::move(label)) {
    check_limits(*context_, size_, label_);
    VkDevice device = context_->device();
    VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    info.size = size_;
    info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT |
                 VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    VKF_CHECK(vkCreateBuffer(device, &info, nullptr, &buffer_));
    VkMemoryRequirements req{};
    vkGetBufferMemoryRequirements(device, buffer_, &req);

    VkMemoryPropertyFlags host = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    uint32_t type = 0;
    try {
        if (kind_ == MemoryKind::Device)
            type = context_->find_memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, 0);
        else if (kind_ == MemoryKind::Upload)
            type = context_->find_memory_type(req.memoryTypeBits, host, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
        else
            type = context_->find_memory_type(req.memoryTypeBits, host, VK_MEMORY_PROPERTY_HOST_CACHED_BIT);
        if (req.size > context_->heap_size_of_type(type))
            throw std::invalid_argument("buffer '" + label_ + "' of " + std::to_string(req.size) +
                                        " bytes is larger than its memory heap (" +
                                        std::to_string(context_->heap_size_of_type(type)) + " bytes)");
    } catch (...) {
        vkDestroyBuffer(device, buffer_, nullptr);
        throw;
    }
    VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    alloc.allocationSize = req.size;
    alloc.memoryTypeIndex = type;
    VkResult result = vkAllocateMemory(device, &alloc, nullptr, &memory_);
    if (result != VK_SUCCESS) {
        vkDestroyBuffer(device, buffer_, nullptr);
        VKF_CHECK(result);
    }
    VKF_CHECK(vkBindBufferMemory(device, buffer_, memory_, 0));
    allocation_ = req.size;
    context_->count_allocation(static_cast<int64_t>(allocation_));
    if ((context_->memory_flags(type) & host) == host) VKF_CHECK(vkMapMemory(device, memory_, 0, VK_WHOLE_SIZE, 0, &mapped_));
}

Buffer::~Buffer() {
    VkDevice device = context_->device();
    if (memory_) vkFreeMemory(device, memory_, nullptr);
    if (buffer_) vkDestroyBuffer(device, buffer_, nullptr);
    context_->count_allocation(-static_cast<int64_t>(allocation_));
}

void Buffer::check_range(uint64_t bytes, uint64_t offset, const char* what) const {
    if (offset > size_ || bytes > size_ - offset)
        throw std::invalid_argument(std::string(what) + " of " + std::to_string(bytes) + " bytes at offset " +
                                    std::to_string(offset) + " does not fit buffer '" + label_ + "' of " +
                                    std::to_string(size_) + " bytes");
}

void Buffer::upload(const void* data, uint64_t bytes, uint64_t offset) {
    check_range(bytes, offset, "upload");
    if (bytes == 0) return;
    if (mapped_) {
        std::memcpy(static_cast<char*>(mapped_) + offset, data, bytes);
        return;
    }
    Staging staging(*context_, bytes);
    std::memcpy(staging.mapped, data, bytes);
    context_->run_now([&](VkCommandBuffer cmd) {
        VkBufferCopy region{0, offset, bytes};
        vkCmdCopyBuffer(cmd, staging.buffer, buffer_, 1, &region);
    });
}

void Buffer::download(void* data, uint64_t bytes, uint64_t offset) const {
    check_range(bytes, offset, "download");
    if (bytes == 0) return;
    if (mapped_) {
        std::memcpy(data, static_cast<const char*>(mapped_) + offset, bytes);
        return;
    }
    Staging staging(*context_, bytes);
    context_->run_now([&](VkCommandBuffer cmd) {
        VkBufferCopy region{offset, 0, bytes};
        vkCmdCopyBuffer(cmd, buffer_, staging.buffer, 1, &region);
    });
    std::memcpy(data, staging.mapped, bytes);
}

}  // namespace vkf
