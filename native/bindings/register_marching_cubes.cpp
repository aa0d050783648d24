#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "../engine/context.hpp"
#include "../stages/marching_cubes.hpp"
#include "../stages/sparse_marching_cubes.hpp"
#include "numpy_util.hpp"
#include "stages.hpp"

namespace py = pybind11;

namespace vkf::bindings {
namespace {

py::dict to_dict(HostMesh&& m) {
    py::dict out;
    out["positions"] = rows(std::move(m.positions), 3);
    out["normals"] = rows(std::move(m.normals), 3);
    out["triangles"] = rows(std::move(m.triangles), 3);
    out["colors"] = m.colors.empty() ? py::object(py::none()) : py::object(rows(std::move(m.colors), 1));
    if (!m.block_first.empty()) out["block_first"] = rows(std::move(m.block_first), 2);
    return out;
}

}  // namespace

void register_marching_cubes(py::module_& m) {
    py::class_<MarchingCubes, std::shared_ptr<MarchingCubes>>(m, "MarchingCubes")
        .def(py::init<std::shared_ptr<Context>, const GridDesc&>(), py::arg("context"), py::arg("desc"))
        .def(
            "extract",
            [](MarchingCubes& mc, const VoxelGrid& grid, float min_weight) {
                HostMesh mesh;
                {
                    py::gil_scoped_release release;
                    mesh = mc.extract(grid, min_weight);
                }
                return to_dict(std::move(mesh));
            },
            py::arg("grid"), py::arg("min_weight"))
        .def_property_readonly("stage_ms", &MarchingCubes::stage_ms)
        .def_static("min_weight_raw", &MarchingCubes::min_weight_raw, py::arg("min_weight"), py::arg("max_weight"));
    py::class_<SparseMarchingCubes, std::shared_ptr<SparseMarchingCubes>>(m, "SparseMarchingCubes")
        .def(py::init<std::shared_ptr<Context>>(), py::arg("context"))
        .def(
            "extract",
            [](SparseMarchingCubes& mc, const BlockMap& map, float min_weight) {
                HostMesh mesh;
                {
                    py::gil_scoped_release release;
                    mesh = mc.extract(map, min_weight);
                }
                return to_dict(std::move(mesh));
            },
            py::arg("map"), py::arg("min_weight"))
        .def_property_readonly("stage_ms", &SparseMarchingCubes::stage_ms);
}

}  // namespace vkf::bindings
