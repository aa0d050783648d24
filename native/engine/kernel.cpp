#include "kernel.hpp"

#include <stdexcept>

#include "context.hpp"
#include "error.hpp"
#include "shader_library.hpp"
#include "spirv_info.hpp"

namespace vkf {

Kernel::Kernel(std::shared_ptr<Context> context, std::string name, const std::vector<uint32_t>& spirv,
               uint32_t push_constant_bytes, const std::vector<uint32_t>& specialization)
    : context_(std::move(context)), name_(std::move(name)), push_bytes_(push_constant_bytes) {
    SpirvInfo info = inspect_spirv(spirv, name_);
    local_size_ = info.local_size;
    for (uint32_t i = 0; i < info.bindings.size(); ++i)
        if (info.bindings[i] != i)
            throw std::invalid_argument("kernel '" + name_ + "': bindings must be 0..n-1 without gaps");
    buffer_count_ = static_cast<uint32_t>(info.bindings.size());
    const DeviceInfo& d = context_->selected();
    if (push_bytes_ % 4 != 0 || push_bytes_ > d.max_push_constants_size)
        throw std::invalid_argument("kernel '" + name_ + "': push constants of " + std::to_string(push_bytes_) +
                                    " bytes (multiple of 4, at most " + std::to_string(d.max_push_constants_size) +
                                    ") are not possible");
    if (buffer_count_ > d.max_per_stage_storage_buffers)
        throw std::invalid_argument("kernel '" + name_ + "' binds " + std::to_string(buffer_count_) +
                                    " storage buffers; the device allows " +
                                    std::to_string(d.max_per_stage_storage_buffers));
    uint64_t invocations = uint64_t(local_size_[0]) * local_size_[1] * local_size_[2];
    if (invocations > d.max_compute_work_group_invocations)
        throw std::invalid_argument("kernel '" + name_ + "': local size of " + std::to_string(invocations) +
                                    " invocations exceeds the device's " +
                                    std::to_string(d.max_compute_work_group_invocations));

    VkDevice device = context_->device();
    try {
        std::vector<VkDescriptorSetLayoutBinding> bindings(buffer_count_);
        for (uint32_t i = 0; i < buffer_count_; ++i)
            bindings[i] = {i, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
        VkDescriptorSetLayoutCreateInfo set_info{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
        set_info.bindingCount = buffer_count_;
        set_info.pBindings = bindings.data();
        VKF_CHECK(vkCreateDescriptorSetLayout(device, &set_info, nullptr, &set_layout_));

        VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes_};
        VkPipelineLayoutCreateInfo layout_info{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
        layout_info.setLayoutCount = 1;
        layout_info.pSetLayouts = &set_layout_;
        layout_info.pushConstantRangeCount = push_bytes_ ? 1 : 0;
        layout_info.pPushConstantRanges = &range;
        VKF_CHECK(vkCreatePipelineLayout(device, &layout_info, nullptr, &layout_));

        VkShaderModuleCreateInfo module_info{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
        module_info.codeSize = spirv.size() * sizeof(uint32_t);
        module_info.pCode = spirv.data();
        VkShaderModule module = VK_NULL_HANDLE;
        VKF_CHECK(vkCreateShaderModule(device, &module_info, nullptr, &module));
        VkComputePipelineCreateInfo pipe{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
        pipe.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO};
        pipe.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
        pipe.stage.module = module;
        pipe.stage.pName = "main";
        std::vector<VkSpecializationMapEntry> entries;
        for (uint32_t i = 0; i < specialization.size(); ++i)
            entries.push_back({i, i * uint32_t(sizeof(uint32_t)), sizeof(uint32_t)});
        VkSpecializationInfo spec{static_cast<uint32_t>(entries.size()), entries.data(),
                                  specialization.size() * sizeof(uint32_t), specialization.data()};
        if (!specialization.empty()) pipe.stage.pSpecializationInfo = &spec;
        pipe.layout = layout_;
        VkResult result = vkCreateComputePipelines(device, VK_NULL_HANDLE, 1, &pipe, nullptr, &pipeline_);
        vkDestroyShaderModule(device, module, nullptr);
        VKF_CHECK(result);
    } catch (...) {
        destroy();
        throw;
    }
}

Kernel::~Kernel() { destroy(); }

void Kernel::destroy() {
    VkDevice device = context_->device();
    if (pipeline_) vkDestroyPipeline(device, pipeline_, nullptr);
    if (layout_) vkDestroyPipelineLayout(device, layout_, nullptr);
    if (set_layout_) vkDestroyDescriptorSetLayout(device, set_layout_, nullptr);
    pipeline_ = VK_NULL_HANDLE;
    layout_ = VK_NULL_HANDLE;
    set_layout_ = VK_NULL_HANDLE;
}

std::shared_ptr<Kernel> load_kernel(std::shared_ptr<Context> context, const std::string& name,
                                    uint32_t push_constant_bytes, const std::vector<uint32_t>& specialization) {
    return std::make_shared<Kernel>(std::move(context), name, shader_spirv(name), push_constant_bytes,
                                    specialization);
}

KernelVariants::KernelVariants(std::shared_ptr<Context> context, std::string name, uint32_t push_constant_bytes)
    : context_(std::move(context)), name_(std::move(name)), push_bytes_(push_constant_bytes) {}

const Kernel& KernelVariants::operator()(const std::vector<uint32_t>& specialization) {
    auto& k = variants_[specialization];
    if (!k) k = load_kernel(context_, name_, push_bytes_, specialization);
    return *k;
}

}  // namespace vkf
