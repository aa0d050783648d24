// A storage buffer bound whole to shaders. Every buffer is bindable, so its size is checked
// against maxStorageBufferRange (and allocation/heap limits) before anything is created.
#pragma once

#include <vulkan/vulkan.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace vkf {

class Context;

enum class MemoryKind {
    Device,    // device-local; host access goes through a staging copy unless it is also mappable
    Upload,    // host-visible, written by the host each frame (device-local where possible)
    Readback,  // host-visible and cached where possible, written by shaders, read by the host
};

class Buffer {
public:
    Buffer(std::shared_ptr<Context> context, uint64_t size_bytes, MemoryKind kind, std::string label = "");
    ~Buffer();
    Buffer(const Buffer&) = delete;
    Buffer& operator=(const Buffer&) = delete;

    VkBuffer handle() const { return buffer_; }
    uint64_t size() const { return size_; }
    MemoryKind kind() const { return kind_; }
    const std::string& label() const { return label_; }
    bool mappable() const { return mapped_ != nullptr; }
    Context& context() const { return *context_; }

    // Copy `bytes` bytes between host memory and the buffer at `offset`. Waits for the device when
    // the buffer is not mappable; the caller must not have work in flight that writes this buffer.
    void upload(const void* data, uint64_t bytes, uint64_t offset = 0);
    void download(void* data, uint64_t bytes, uint64_t offset = 0) const;
    // Host pointer for mappable buffers (nullptr otherwise).
    void* mapped() const { return mapped_; }

private:
    std::shared_ptr<Context> context_;
    uint64_t size_ = 0;
    MemoryKind kind_;
    std::string label_;
    VkBuffer buffer_ = VK_NULL_HANDLE;
    VkDeviceMemory memory_ = VK_NULL_HANDLE;
    void* mapped_ = nullptr;
    uint64_t allocation_ = 0;  // bytes counted in Context::allocated_bytes

    void check_range(uint64_t bytes, uint64_t offset, const char* what) const;
};

}  // namespace vkf
