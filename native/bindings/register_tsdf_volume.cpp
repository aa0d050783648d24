#include "stages.hpp"

namespace vkf::bindings {

void register_tsdf_volume(pybind11::module_&) {}

}  // namespace vkf::bindings
