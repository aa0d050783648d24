// Error types of the engine. Every VkResult is checked with VKF_CHECK; failures become
// vkf::VulkanError (raised in Python as vkfusion.VulkanError). Bad arguments and requests beyond
// device limits are std::invalid_argument (Python ValueError), raised before anything is submitted.
#pragma once

#include <vulkan/vulkan.h>

#include <stdexcept>
#include <string>

namespace vkf {

const char* result_name(VkResult result);

class VulkanError : public std::runtime_error {
public:
    VulkanError(const std::string& call, VkResult result, const std::string& where);
    VkResult result() const { return result_; }
    const std::string& call() const { return call_; }

private:
    std::string call_;
    VkResult result_;
};

// Throws VulkanError unless `result` is VK_SUCCESS (or another non-negative success code).
void check(VkResult result, const char* call, const char* file, int line);

}  // namespace vkf

#define VKF_CHECK(expr) ::vkf::check((expr), #expr, __FILE__, __LINE__)
