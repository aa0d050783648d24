// SPIR-V of every shaders/*.comp, embedded at build time. VKFUSION_SHADER_DIR may name a folder
// of <name>.spv files that take precedence (to iterate on shaders without rebuilding).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace vkf {

// Throws std::invalid_argument when no shader of that name exists.
std::vector<uint32_t> shader_spirv(const std::string& name);
std::vector<std::string> shader_names();

}  // namespace vkf
