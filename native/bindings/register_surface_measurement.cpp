#include "stages.hpp"

namespace vkf::bindings {

void register_surface_measurement(pybind11::module_&) {}

}  // namespace vkf::bindings
