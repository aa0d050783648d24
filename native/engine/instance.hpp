// RAII Vulkan instance, with the Khronos validation layer and a debug messenger when asked.
#pragma once

#include <vulkan/vulkan.h>

namespace vkf {

class Instance {
public:
    // validation: enable VK_LAYER_KHRONOS_validation and collect its messages (see validation_log).
    // Throws VulkanError if the layer was asked for and is not installed.
    explicit Instance(bool validation);
    ~Instance();
    Instance(const Instance&) = delete;
    Instance& operator=(const Instance&) = delete;

    VkInstance handle() const { return instance_; }
    bool validation() const { return messenger_ != VK_NULL_HANDLE; }

private:
    VkInstance instance_ = VK_NULL_HANDLE;
    VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
};

// True when VKFUSION_VALIDATION is set to something other than "" or "0".
bool validation_requested_by_env();

}  // namespace vkf
