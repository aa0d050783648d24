#include "shader_library.hpp"

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "embedded_shaders.hpp"

namespace vkf {
namespace {

bool read_override(const std::string& name, std::vector<uint32_t>& words) {
    const char* dir = std::getenv("VKFUSION_SHADER_DIR");
    if (!dir || !*dir) return false;
    std::ifstream file(std::string(dir) + "/" + name + ".spv", std::ios::binary);
    if (!file) return false;
    std::vector<char> bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
    if (bytes.size() % 4 != 0)
        throw std::invalid_argument(std::string(dir) + "/" + name + ".spv: size is not a multiple of 4 bytes");
    words.resize(bytes.size() / 4);
    std::copy(bytes.begin(), bytes.end(), reinterpret_cast<char*>(words.data()));
    return true;
}

}  // namespace

std::vector<uint32_t> shader_spirv(const std::string& name) {
    std::vector<uint32_t> words;
    if (read_override(name, words)) return words;
    for (const EmbeddedShader& s : embedded_shaders())
        if (name == s.name) return std::vector<uint32_t>(s.words, s.words + s.word_count);
    throw std::invalid_argument("no shader named '" + name + "' in the shader library");
}

std::vector<std::string> shader_names() {
    std::vector<std::string> names;
    for (const EmbeddedShader& s : embedded_shaders()) names.emplace_back(s.name);
    return names;
}

}  // namespace vkf
