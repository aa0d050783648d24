#include "spirv_info.hpp"

#include <algorithm>
#include <map>
#include <stdexcept>

namespace vkf {
namespace {

constexpr uint32_t kMagic = 0x07230203;
constexpr uint32_t kOpEntryPoint = 15;
constexpr uint32_t kOpExecutionMode = 16;
constexpr uint32_t kOpDecorate = 71;
constexpr uint32_t kExecutionModelGLCompute = 5;
constexpr uint32_t kExecutionModeLocalSize = 17;
constexpr uint32_t kDecorationBinding = 33;
constexpr uint32_t kDecorationDescriptorSet = 34;

std::invalid_argument bad(const std::string& name, const std::string& why) {
    return std::invalid_argument("invalid SPIR-V for kernel '" + name + "': " + why);
}

}  // namespace

SpirvInfo inspect_spirv(const std::vector<uint32_t>& words, const std::string& name) {
    if (words.size() < 5) throw bad(name, "shorter than the 5-word header");
    if (words[0] != kMagic) throw bad(name, "wrong magic number");
    SpirvInfo info;
    bool compute = false, local_size = false;
    std::map<uint32_t, uint32_t> binding_of, set_of;
    for (size_t i = 5; i < words.size();) {
        uint32_t count = words[i] >> 16, op = words[i] & 0xffff;
        if (count == 0 || i + count > words.size())
            throw bad(name, "instruction at word " + std::to_string(i) + " overruns the module");
        if (op == kOpEntryPoint && count >= 3 && words[i + 1] == kExecutionModelGLCompute) compute = true;
        if (op == kOpExecutionMode && count >= 6 && words[i + 2] == kExecutionModeLocalSize) {
            info.local_size = {words[i + 3], words[i + 4], words[i + 5]};
            local_size = true;
        }
        if (op == kOpDecorate && count >= 4 && words[i + 2] == kDecorationBinding) binding_of[words[i + 1]] = words[i + 3];
        if (op == kOpDecorate && count >= 4 && words[i + 2] == kDecorationDescriptorSet) set_of[words[i + 1]] = words[i + 3];
        i += count;
    }
    if (!compute) throw bad(name, "no GLCompute entry point");
    if (!local_size) throw bad(name, "no literal LocalSize execution mode");
    for (const auto& [id, set] : set_of)
        if (set != 0) throw bad(name, "resource %" + std::to_string(id) + " is in descriptor set " + std::to_string(set));
    for (const auto& [id, binding] : binding_of) info.bindings.push_back(binding);
    std::sort(info.bindings.begin(), info.bindings.end());
    info.bindings.erase(std::unique(info.bindings.begin(), info.bindings.end()), info.bindings.end());
    return info;
}

}  // namespace vkf
