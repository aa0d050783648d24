#include "context.hpp"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <stdexcept>

#include "error.hpp"

namespace vkf {
namespace {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
    return s;
}

bool is_index(const std::string& s) {
    return !s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
}

std::string effective_selector(const std::string& selector) {
    if (!selector.empty()) return selector;
    const char* env = std::getenv("VKFUSION_DEVICE");
    return env ? std::string(env) : std::string();
}

std::vector<VkPhysicalDevice> physical_devices(VkInstance instance) {
    uint32_t count = 0;
    VKF_CHECK(vkEnumeratePhysicalDevices(instance, &count, nullptr));
    std::vector<VkPhysicalDevice> devices(count);
    VKF_CHECK(vkEnumeratePhysicalDevices(instance, &count, devices.data()));
    return devices;
}

std::string device_list(const std::vector<DeviceInfo>& infos) {
    std::string s;
    for (const auto& d : infos) s += (s.empty() ? "" : ", ") + std::to_string(d.index) + ": " + d.name;
    return s.empty() ? "none" : s;
}

// Marks exactly one device as selected and gives every other one its reason; returns its index.
size_t select(std::vector<DeviceInfo>& infos, const std::vector<std::string>& unsuitable,
              const std::string& selector) {
    if (infos.empty())
        throw std::invalid_argument("no Vulkan devices found (is a driver installed? Debian: mesa-vulkan-drivers)");
    bool by_index = is_index(selector);
    auto matches = [&](const DeviceInfo& d) {
        if (selector.empty()) return true;
        if (by_index) return std::to_string(d.index) == selector;
        return lower(d.name).find(lower(selector)) != std::string::npos;
    };
    size_t best = infos.size();
    for (size_t i = 0; i < infos.size(); ++i) {
        if (!infos[i].suitable || !matches(infos[i])) continue;
        if (best == infos.size() || type_rank(infos[i].type) > type_rank(infos[best].type)) best = i;
    }
    if (best == infos.size()) {
        std::string why = selector.empty() ? "no suitable Vulkan device"
                                           : "device selector '" + selector + "' matches no suitable device";
        throw std::invalid_argument(why + " (devices: " + device_list(infos) + ")");
    }
    for (size_t i = 0; i < infos.size(); ++i) {
        infos[i].selected = (i == best);
        if (i == best) continue;
        if (!infos[i].suitable)
            infos[i].rejected_reason = "unsuitable: " + unsuitable[i];
        else if (!matches(infos[i]))
            infos[i].rejected_reason = "does not match device selector '" + selector + "'";
        else
            infos[i].rejected_reason = "lower preference (" + infos[i].type + ") than " + infos[best].name + " (" +
                                       infos[best].type + ")";
    }
    return best;
}

std::vector<DeviceInfo> describe_all(VkInstance instance, std::vector<std::string>& unsuitable) {
    std::vector<DeviceInfo> infos;
    auto devices = physical_devices(instance);
    unsuitable.assign(devices.size(), "");
    for (uint32_t i = 0; i < devices.size(); ++i) infos.push_back(describe_device(devices[i], i, unsuitable[i]));
    return infos;
}

}  // namespace

std::vector<DeviceInfo> Context::list_devices(const std::string& selector) {
    Instance instance(false);
    std::vector<std::string> unsuitable;
    auto infos = describe_all(instance.handle(), unsuitable);
    select(infos, unsuitable, effective_selector(selector));
    return infos;
}

Context::Context(const ContextOptions& options) {
    instance_ = std::make_unique<Instance>(options.validation || validation_requested_by_env());
    std::vector<std::string> unsuitable;
    devices_ = describe_all(instance_->handle(), unsuitable);
    selected_index_ = select(devices_, unsuitable, effective_selector(options.device_selector));
    physical_ = physical_devices(instance_->handle())[selected_index_];
    VkPhysicalDeviceProperties props{};
    vkGetPhysicalDeviceProperties(physical_, &props);
    limits_ = props.limits;
    vkGetPhysicalDeviceMemoryProperties(physical_, &memory_);
    create_device();
}

void Context::create_device() {
    compute_family_ = find_compute_family(physical_);
    uint32_t transfer_family = find_transfer_family(physical_);
    float priority = 1.0f;
    std::vector<VkDeviceQueueCreateInfo> queues;
    VkDeviceQueueCreateInfo q{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    q.queueFamilyIndex = compute_family_;
    q.queueCount = 1;
    q.pQueuePriorities = &priority;
    queues.push_back(q);
    if (transfer_family != UINT32_MAX) {
        q.queueFamilyIndex = transfer_family;
        queues.push_back(q);
    }
    VkDeviceCreateInfo info{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    info.queueCreateInfoCount = static_cast<uint32_t>(queues.size());
    info.pQueueCreateInfos = queues.data();
    VKF_CHECK(vkCreateDevice(physical_, &info, nullptr, &device_));
    vkGetDeviceQueue(device_, compute_family_, 0, &compute_queue_);
    if (transfer_family != UINT32_MAX) vkGetDeviceQueue(device_, transfer_family, 0, &transfer_queue_);

    VkCommandPoolCreateInfo pool{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pool.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT | VK_COMMAND_POOL_CREATE_TRANSIENT_BIT;
    pool.queueFamilyIndex = compute_family_;
    VKF_CHECK(vkCreateCommandPool(device_, &pool, nullptr, &once_pool_));
    VkFenceCreateInfo fence{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    VKF_CHECK(vkCreateFence(device_, &fence, nullptr, &once_fence_));
}

Context::~Context() {
    if (device_ != VK_NULL_HANDLE) {
        vkDeviceWaitIdle(device_);
        vkDestroyFence(device_, once_fence_, nullptr);
        vkDestroyCommandPool(device_, once_pool_, nullptr);
        vkDestroyDevice(device_, nullptr);
    }
}

uint32_t Context::find_memory_type(uint32_t type_bits, VkMemoryPropertyFlags required,
                                   VkMemoryPropertyFlags preferred) const {
    uint32_t fallback = UINT32_MAX;
    for (uint32_t i = 0; i < memory_.memoryTypeCount; ++i) {
        if (!(type_bits & (1u << i))) continue;
        VkMemoryPropertyFlags flags = memory_.memoryTypes[i].propertyFlags;
        if ((flags & required) != required) continue;
        if ((flags & preferred) == preferred) return i;
        if (fallback == UINT32_MAX) fallback = i;
    }
    if (fallback == UINT32_MAX)
        throw std::invalid_argument("no Vulkan memory type with the required properties on " + selected().name);
    return fallback;
}

VkMemoryPropertyFlags Context::memory_flags(uint32_t type_index) const {
    return memory_.memoryTypes[type_index].propertyFlags;
}

uint64_t Context::heap_size_of_type(uint32_t type_index) const {
    return memory_.memoryHeaps[memory_.memoryTypes[type_index].heapIndex].size;
}

void Context::run_now(const std::function<void(VkCommandBuffer)>& record) {
    VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    alloc.commandPool = once_pool_;
    alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    alloc.commandBufferCount = 1;
    VkCommandBuffer cmd = VK_NULL_HANDLE;
    VKF_CHECK(vkAllocateCommandBuffers(device_, &alloc, &cmd));
    struct Free {
        VkDevice d;
        VkCommandPool p;
        VkCommandBuffer c;
        ~Free() { vkFreeCommandBuffers(d, p, 1, &c); }
    } free_cmd{device_, once_pool_, cmd};
    VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    VKF_CHECK(vkBeginCommandBuffer(cmd, &begin));
    record(cmd);
    VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    barrier.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_SHADER_WRITE_BIT;
    barrier.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                         VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &barrier, 0, nullptr, 0, nullptr);
    VKF_CHECK(vkEndCommandBuffer(cmd));
    VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
    submit.commandBufferCount = 1;
    submit.pCommandBuffers = &cmd;
    VKF_CHECK(vkResetFences(device_, 1, &once_fence_));
    VKF_CHECK(vkQueueSubmit(compute_queue_, 1, &submit, once_fence_));
    wait_fence(once_fence_, kDefaultTimeoutNs);
}

void Context::wait_fence(VkFence fence, uint64_t timeout_ns) const {
    VkResult result = vkWaitForFences(device_, 1, &fence, VK_TRUE, timeout_ns);
    if (result == VK_TIMEOUT)
        throw VulkanError("vkWaitForFences (timed out after " + std::to_string(timeout_ns / 1000000) + " ms)",
                          result, "Context::wait_fence");
    VKF_CHECK(result);
}

}  // namespace vkf
