// Table of SPIR-V modules generated at build time by tools/embed_spirv.py.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace vkf {

struct EmbeddedShader {
    const char* name;
    const uint32_t* words;
    size_t word_count;
};

const std::vector<EmbeddedShader>& embedded_shaders();

}  // namespace vkf
