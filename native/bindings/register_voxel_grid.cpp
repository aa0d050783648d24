#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "../engine/context.hpp"
#include "../stages/voxel_grid.hpp"
#include "stages.hpp"

namespace py = pybind11;

namespace vkf::bindings {
namespace {

using Packed = py::array_t<uint32_t, py::array::c_style | py::array::forcecast>;

void check_count(const VoxelGrid& g, const Packed& a, const char* what) {
    if (static_cast<uint64_t>(a.size()) != g.voxel_count())
        throw std::invalid_argument(std::string(what) + " must hold " + std::to_string(g.voxel_count()) +
                                    " packed voxels, got " + std::to_string(a.size()));
}

}  // namespace

void register_voxel_grid(py::module_& m) {
    py::class_<GridDesc>(m, "GridDesc")
        .def(py::init<>())
        .def_readwrite("resolution", &GridDesc::resolution)
        .def_readwrite("voxel_size_m", &GridDesc::voxel_size_m)
        .def_readwrite("origin_m", &GridDesc::origin_m)
        .def_readwrite("truncation_m", &GridDesc::truncation_m)
        .def_readwrite("max_weight", &GridDesc::max_weight)
        .def_readwrite("color", &GridDesc::color);
    py::class_<VoxelGrid, std::shared_ptr<VoxelGrid>>(m, "VoxelGrid")
        .def(py::init<std::shared_ptr<Context>, const GridDesc&>(), py::arg("context"), py::arg("desc"))
        .def_property_readonly("desc", &VoxelGrid::desc)
        .def_property_readonly("voxel_count", &VoxelGrid::voxel_count)
        .def_property_readonly("slab_count", &VoxelGrid::slab_count)
        .def("clear", &VoxelGrid::clear, py::call_guard<py::gil_scoped_release>())
        .def("upload_tsdf", [](VoxelGrid& g, const Packed& a) { check_count(g, a, "packed TSDF"); g.upload_tsdf(a.data()); })
        .def("download_tsdf", [](const VoxelGrid& g) {
            Packed out(static_cast<py::ssize_t>(g.voxel_count()));
            g.download_tsdf(out.mutable_data());
            return out;
        })
        .def_property_readonly("brick_resolution", &VoxelGrid::brick_resolution)
        .def("download_brick_flags", [](const VoxelGrid& g) {
            Packed out(static_cast<py::ssize_t>(g.brick_count()));
            g.download_brick_flags(out.mutable_data());
            return out;
        })
        .def("upload_color", [](VoxelGrid& g, const Packed& a) { check_count(g, a, "packed colour"); g.upload_color(a.data()); })
        .def("download_color", [](const VoxelGrid& g) {
            Packed out(static_cast<py::ssize_t>(g.voxel_count()));
            g.download_color(out.mutable_data());
            return out;
        });
}

}  // namespace vkf::bindings
