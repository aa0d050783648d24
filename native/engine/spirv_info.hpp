// Just enough SPIR-V parsing to reject garbage before the driver sees it and to learn a compute
// module's local size and descriptor bindings.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace vkf {

struct SpirvInfo {
    std::array<uint32_t, 3> local_size{1, 1, 1};
    std::vector<uint32_t> bindings;  // binding numbers in descriptor set 0, sorted, unique
};

// Throws std::invalid_argument naming `name` when `words` is not a GLCompute SPIR-V module with a
// literal LocalSize and every resource in descriptor set 0.
SpirvInfo inspect_spirv(const std::vector<uint32_t>& words, const std::string& name);

}  // namespace vkf
