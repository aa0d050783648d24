#pragma once

#include <pybind11/pybind11.h>

namespace vkf::bindings {

void register_engine(pybind11::module_& m);
// Every stage's bindings; each stage adds a register_<stage> function called from here.
void register_stages(pybind11::module_& m);

}  // namespace vkf::bindings
