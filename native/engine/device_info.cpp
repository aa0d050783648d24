#include "device_info.hpp"

namespace vkf {
namespace {

std::string type_name(VkPhysicalDeviceType type) {
    switch (type) {
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU:
            return "discrete";
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU:
            return "integrated";
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU:
            return "virtual";
        case VK_PHYSICAL_DEVICE_TYPE_CPU:
            return "cpu";
        default:
            return "other";
    }
}

std::string version_string(uint32_t v) {
    return std::to_string(VK_API_VERSION_MAJOR(v)) + "." + std::to_string(VK_API_VERSION_MINOR(v)) + "." +
           std::to_string(VK_API_VERSION_PATCH(v));
}

std::vector<VkQueueFamilyProperties> queue_families(VkPhysicalDevice device) {
    uint32_t count = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(device, &count, nullptr);
    std::vector<VkQueueFamilyProperties> families(count);
    vkGetPhysicalDeviceQueueFamilyProperties(device, &count, families.data());
    return families;
}

}  // namespace

int type_rank(const std::string& type) {
    if (type == "discrete") return 4;
    if (type == "integrated") return 3;
    if (type == "virtual") return 2;
    if (type == "cpu") return 1;
    return 0;
}

uint32_t find_compute_family(VkPhysicalDevice device) {
    auto families = queue_families(device);
    uint32_t best = UINT32_MAX;
    for (uint32_t i = 0; i < families.size(); ++i) {
        if (!(families[i].queueFlags & VK_QUEUE_COMPUTE_BIT) || families[i].queueCount == 0) continue;
        if (best == UINT32_MAX || (families[i].queueFlags & VK_QUEUE_GRAPHICS_BIT)) best = i;
    }
    return best;
}

uint32_t find_transfer_family(VkPhysicalDevice device) {
    auto families = queue_families(device);
    for (uint32_t i = 0; i < families.size(); ++i) {
        VkQueueFlags f = families[i].queueFlags;
        if ((f & VK_QUEUE_TRANSFER_BIT) && !(f & (VK_QUEUE_GRAPHICS_BIT | VK_QUEUE_COMPUTE_BIT)) &&
            families[i].queueCount > 0)
            return i;
    }
    return UINT32_MAX;
}

DeviceInfo describe_device(VkPhysicalDevice device, uint32_t index, std::string& unsuitable_reason) {
    VkPhysicalDeviceProperties props{};
    vkGetPhysicalDeviceProperties(device, &props);
    DeviceInfo info;
    info.index = index;
    info.name = props.deviceName;
    info.type = type_name(props.deviceType);
    info.api_version = version_string(props.apiVersion);
    info.vendor_id = props.vendorID;
    info.device_id = props.deviceID;
    const VkPhysicalDeviceLimits& l = props.limits;
    info.max_storage_buffer_range = l.maxStorageBufferRange;
    info.max_push_constants_size = l.maxPushConstantsSize;
    info.max_compute_work_group_invocations = l.maxComputeWorkGroupInvocations;
    info.max_per_stage_storage_buffers = l.maxPerStageDescriptorStorageBuffers;
    for (int i = 0; i < 3; ++i) {
        info.max_compute_work_group_count[i] = l.maxComputeWorkGroupCount[i];
        info.max_compute_work_group_size[i] = l.maxComputeWorkGroupSize[i];
    }
    info.timestamp_period_ns = l.timestampPeriod;

    VkPhysicalDeviceSubgroupProperties subgroup{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
    VkPhysicalDeviceMaintenance3Properties maint3{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MAINTENANCE_3_PROPERTIES};
    VkPhysicalDeviceDriverProperties driver{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES};
    subgroup.pNext = &maint3;
    bool has_driver_props = props.apiVersion >= VK_API_VERSION_1_2;
    if (has_driver_props) maint3.pNext = &driver;
    VkPhysicalDeviceProperties2 props2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
    props2.pNext = &subgroup;
    if (props.apiVersion >= VK_API_VERSION_1_1) vkGetPhysicalDeviceProperties2(device, &props2);
    info.subgroup_size = subgroup.subgroupSize;
    info.subgroup_arithmetic = (subgroup.supportedStages & VK_SHADER_STAGE_COMPUTE_BIT) &&
                               (subgroup.supportedOperations & VK_SUBGROUP_FEATURE_ARITHMETIC_BIT);
    info.max_memory_allocation_size = maint3.maxMemoryAllocationSize;
    if (has_driver_props) {
        info.driver = driver.driverName;
        info.driver_info = driver.driverInfo;
    }

    VkPhysicalDeviceMemoryProperties mem{};
    vkGetPhysicalDeviceMemoryProperties(device, &mem);
    for (uint32_t i = 0; i < mem.memoryHeapCount; ++i)
        info.heaps.push_back({mem.memoryHeaps[i].size, (mem.memoryHeaps[i].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT) != 0});

    uint32_t compute = find_compute_family(device);
    info.has_transfer_queue = find_transfer_family(device) != UINT32_MAX;
    if (compute != UINT32_MAX) {
        auto families = queue_families(device);
        info.timestamps = families[compute].timestampValidBits > 0 && l.timestampPeriod > 0.0f;
    }

    unsuitable_reason.clear();
    if (props.apiVersion < VK_API_VERSION_1_1)
        unsuitable_reason = "Vulkan " + info.api_version + " < 1.1 required";
    else if (compute == UINT32_MAX)
        unsuitable_reason = "no queue family with compute";
    else if (l.maxPushConstantsSize < 128)
        unsuitable_reason = "maxPushConstantsSize " + std::to_string(l.maxPushConstantsSize) + " < 128";
    info.suitable = unsuitable_reason.empty();
    return info;
}

}  // namespace vkf
