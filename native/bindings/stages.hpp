// One registration function per stage area, each in its own register_<stage>.cpp.
#pragma once

#include <pybind11/pybind11.h>

namespace vkf::bindings {

void register_voxel_grid(pybind11::module_& m);
void register_marching_cubes(pybind11::module_& m);
void register_surface_measurement(pybind11::module_& m);
void register_tsdf_volume(pybind11::module_& m);
void register_sparse_tsdf_volume(pybind11::module_& m);
void register_icp(pybind11::module_& m);

}  // namespace vkf::bindings
