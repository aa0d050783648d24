// One compute pipeline from one SPIR-V module: its descriptor layout (every binding of set 0 is a
// storage buffer), its push-constant range and its local size (read from the module).
#pragma once

#include <vulkan/vulkan.h>

#include <array>
#include <map>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace vkf {

class Context;

class Kernel {
public:
    // push_constant_bytes: size of the shader's push-constant block (0 for none, multiple of 4).
    // specialization: 32-bit values of the shader's specialisation constants 0..n-1 (constant_id).
    // Throws std::invalid_argument on malformed SPIR-V or limits the device does not meet.
    Kernel(std::shared_ptr<Context> context, std::string name, const std::vector<uint32_t>& spirv,
           uint32_t push_constant_bytes, const std::vector<uint32_t>& specialization = {});
    ~Kernel();
    Kernel(const Kernel&) = delete;
    Kernel& operator=(const Kernel&) = delete;

    const std::string& name() const { return name_; }
    uint32_t buffer_count() const { return buffer_count_; }
    uint32_t push_constant_bytes() const { return push_bytes_; }
    const std::array<uint32_t, 3>& local_size() const { return local_size_; }
    VkPipeline pipeline() const { return pipeline_; }
    VkPipelineLayout layout() const { return layout_; }
    VkDescriptorSetLayout set_layout() const { return set_layout_; }

private:
    std::shared_ptr<Context> context_;
    std::string name_;
    uint32_t buffer_count_ = 0;
    uint32_t push_bytes_ = 0;
    std::array<uint32_t, 3> local_size_{1, 1, 1};
    VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
    VkPipelineLayout layout_ = VK_NULL_HANDLE;
    VkPipeline pipeline_ = VK_NULL_HANDLE;

    void destroy();
};

// Variants of one library kernel by specialisation constants, each created on first use
// (lavapipe runs every branch of a kernel with masked lanes, taken or not, so options that a
// constant decides cost nothing only when they are specialised away).
class KernelVariants {
public:
    KernelVariants(std::shared_ptr<Context> context, std::string name, uint32_t push_constant_bytes);
    const Kernel& operator()(const std::vector<uint32_t>& specialization);

private:
    std::shared_ptr<Context> context_;
    std::string name_;
    uint32_t push_bytes_;
    std::map<std::vector<uint32_t>, std::shared_ptr<Kernel>> variants_;
};

// A kernel from the shader library (embedded SPIR-V, or VKFUSION_SHADER_DIR/<name>.spv).
std::shared_ptr<Kernel> load_kernel(std::shared_ptr<Context> context, const std::string& name,
                                    uint32_t push_constant_bytes, const std::vector<uint32_t>& specialization = {});

}  // namespace vkf
