// Vulkan instance + one logical device with a compute queue (and a transfer queue where the
// device has a dedicated one). Device choice: discrete > integrated > virtual > cpu, unless a
// selector (VKFUSION_DEVICE: index or case-insensitive name substring) says otherwise.
#pragma once

#include <vulkan/vulkan.h>

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "device_info.hpp"
#include "instance.hpp"

namespace vkf {

struct ContextOptions {
    std::string device_selector;  // "" = VKFUSION_DEVICE or automatic choice
    bool validation = false;      // also enabled by VKFUSION_VALIDATION=1
};

class Context {
public:
    explicit Context(const ContextOptions& options = {});
    ~Context();
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;

    // All devices with the selection outcome for `selector` ("" = VKFUSION_DEVICE or automatic).
    // Throws std::invalid_argument when the selector matches no suitable device.
    static std::vector<DeviceInfo> list_devices(const std::string& selector);

    VkInstance instance() const { return instance_->handle(); }
    VkPhysicalDevice physical_device() const { return physical_; }
    VkDevice device() const { return device_; }
    VkQueue compute_queue() const { return compute_queue_; }
    uint32_t compute_family() const { return compute_family_; }
    bool validation() const { return instance_->validation(); }
    const DeviceInfo& selected() const { return devices_[selected_index_]; }
    const std::vector<DeviceInfo>& devices() const { return devices_; }
    const VkPhysicalDeviceLimits& limits() const { return limits_; }

    // A memory type index with all `required` flags (and `preferred` where one has them).
    // Throws std::invalid_argument when no type fits.
    uint32_t find_memory_type(uint32_t type_bits, VkMemoryPropertyFlags required,
                              VkMemoryPropertyFlags preferred) const;
    VkMemoryPropertyFlags memory_flags(uint32_t type_index) const;
    uint64_t heap_size_of_type(uint32_t type_index) const;

    // Records `record` into a one-off command buffer, submits it and waits (setup and readback only,
    // never per frame).
    void run_now(const std::function<void(VkCommandBuffer)>& record);

    // Waits for `fence` with a timeout; throws VulkanError on time-out or device loss.
    void wait_fence(VkFence fence, uint64_t timeout_ns) const;

    // Bytes of device memory held by live Buffers of this context (for memory-growth checks).
    uint64_t allocated_bytes() const { return allocated_bytes_.load(); }
    void count_allocation(int64_t delta_bytes) { allocated_bytes_ += delta_bytes; }

private:
    std::unique_ptr<Instance> instance_;
    std::vector<DeviceInfo> devices_;
    size_t selected_index_ = 0;
    VkPhysicalDevice physical_ = VK_NULL_HANDLE;
    VkPhysicalDeviceLimits limits_{};
    VkPhysicalDeviceMemoryProperties memory_{};
    VkDevice device_ = VK_NULL_HANDLE;
    uint32_t compute_family_ = 0;
    VkQueue compute_queue_ = VK_NULL_HANDLE;
    VkQueue transfer_queue_ = VK_NULL_HANDLE;
    VkCommandPool once_pool_ = VK_NULL_HANDLE;
    VkFence once_fence_ = VK_NULL_HANDLE;
    std::atomic<int64_t> allocated_bytes_{0};

    void create_device();
};

// Fence waits default to this many nanoseconds before raising (a hung GPU becomes an error).
constexpr uint64_t kDefaultTimeoutNs = 60ull * 1000 * 1000 * 1000;

}  // namespace vkf
