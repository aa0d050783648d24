// What we know about one physical device, and why it was or was not selected.
#pragma once

#include <vulkan/vulkan.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace vkf {

struct MemoryHeapInfo {
    uint64_t size_bytes = 0;
    bool device_local = false;
};

struct DeviceInfo {
    uint32_t index = 0;
    std::string name;
    std::string type;  // "discrete", "integrated", "virtual", "cpu" or "other"
    std::string driver;
    std::string driver_info;
    std::string api_version;
    uint32_t vendor_id = 0;
    uint32_t device_id = 0;
    uint64_t max_storage_buffer_range = 0;
    uint64_t max_memory_allocation_size = 0;
    uint32_t max_push_constants_size = 0;
    std::array<uint32_t, 3> max_compute_work_group_count{};
    std::array<uint32_t, 3> max_compute_work_group_size{};
    uint32_t max_compute_work_group_invocations = 0;
    uint32_t max_per_stage_storage_buffers = 0;
    uint32_t subgroup_size = 0;
    bool subgroup_arithmetic = false;
    double timestamp_period_ns = 0.0;
    bool timestamps = false;
    bool has_transfer_queue = false;
    std::vector<MemoryHeapInfo> heaps;
    bool suitable = false;
    bool selected = false;
    std::string rejected_reason;  // empty when selected
};

// Fills everything but `selected`/`rejected_reason`; `suitable` plus a reason when unsuitable.
DeviceInfo describe_device(VkPhysicalDevice device, uint32_t index, std::string& unsuitable_reason);

// Preference rank of a device type: discrete > integrated > virtual > cpu > other.
int type_rank(const std::string& type);

// Queue family with compute (preferring graphics+compute), or UINT32_MAX.
uint32_t find_compute_family(VkPhysicalDevice device);
// Queue family with transfer but neither graphics nor compute (a DMA engine), or UINT32_MAX.
uint32_t find_transfer_family(VkPhysicalDevice device);

}  // namespace vkf
