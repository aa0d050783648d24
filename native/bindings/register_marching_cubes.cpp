#include "stages.hpp"

namespace vkf::bindings {

void register_marching_cubes(pybind11::module_&) {}

}  // namespace vkf::bindings
