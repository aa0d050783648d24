#include "error.hpp"

namespace vkf {

const char* result_name(VkResult result) {
    switch (result) {
#define VKF_CASE(name) \
    case name:         \
        return #name;
        VKF_CASE(VK_SUCCESS)
        VKF_CASE(VK_NOT_READY)
        VKF_CASE(VK_TIMEOUT)
        VKF_CASE(VK_EVENT_SET)
        VKF_CASE(VK_EVENT_RESET)
        VKF_CASE(VK_INCOMPLETE)
        VKF_CASE(VK_ERROR_OUT_OF_HOST_MEMORY)
        VKF_CASE(VK_ERROR_OUT_OF_DEVICE_MEMORY)
        VKF_CASE(VK_ERROR_INITIALIZATION_FAILED)
        VKF_CASE(VK_ERROR_DEVICE_LOST)
        VKF_CASE(VK_ERROR_MEMORY_MAP_FAILED)
        VKF_CASE(VK_ERROR_LAYER_NOT_PRESENT)
        VKF_CASE(VK_ERROR_EXTENSION_NOT_PRESENT)
        VKF_CASE(VK_ERROR_FEATURE_NOT_PRESENT)
        VKF_CASE(VK_ERROR_INCOMPATIBLE_DRIVER)
        VKF_CASE(VK_ERROR_TOO_MANY_OBJECTS)
        VKF_CASE(VK_ERROR_FORMAT_NOT_SUPPORTED)
        VKF_CASE(VK_ERROR_FRAGMENTED_POOL)
        VKF_CASE(VK_ERROR_UNKNOWN)
        VKF_CASE(VK_ERROR_OUT_OF_POOL_MEMORY)
        VKF_CASE(VK_ERROR_INVALID_EXTERNAL_HANDLE)
        VKF_CASE(VK_ERROR_FRAGMENTATION)
        VKF_CASE(VK_ERROR_INVALID_SHADER_NV)
#undef VKF_CASE
        default:
            return "VK_RESULT_UNKNOWN";
    }
}

static std::string message(const std::string& call, VkResult result, const std::string& where) {
    return call + " failed with " + result_name(result) + " (" + std::to_string(static_cast<int>(result)) +
           ") at " + where;
}

VulkanError::VulkanError(const std::string& call, VkResult result, const std::string& where)
    : std::runtime_error(message(call, result, where)), call_(call), result_(result) {}

void check(VkResult result, const char* call, const char* file, int line) {
    if (result >= 0) return;
    std::string where = std::string(file) + ":" + std::to_string(line);
    auto slash = where.find_last_of('/');
    if (slash != std::string::npos) where = where.substr(slash + 1);
    throw VulkanError(call, result, where);
}

}  // namespace vkf
