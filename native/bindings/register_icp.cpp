#include "stages.hpp"

namespace vkf::bindings {

void register_icp(pybind11::module_&) {}

}  // namespace vkf::bindings
