#include "register.hpp"
#include "stages.hpp"

namespace vkf::bindings {

void register_stages(pybind11::module_& m) {
    register_voxel_grid(m);
    register_surface_measurement(m);
    register_marching_cubes(m);
    register_tsdf_volume(m);
    register_sparse_tsdf_volume(m);
    register_icp(m);
}

}  // namespace vkf::bindings
