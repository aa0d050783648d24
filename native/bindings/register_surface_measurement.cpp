// vkfusion._native.SurfaceMeasurement: numpy <-> vkf::SurfaceMeasurement, forwarding only.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <stdexcept>
#include <string>

#include "../engine/buffer.hpp"
#include "../engine/command_stream.hpp"
#include "../engine/context.hpp"
#include "../stages/surface_measurement.hpp"
#include "stages.hpp"

namespace py = pybind11;

namespace vkf::bindings {
namespace {

template <typename T>
const T* image_data(const SurfaceMeasurement& s, const py::array_t<T, py::array::c_style>& a, const char* name) {
    auto [w, h] = s.level_size(0);
    if (a.ndim() != 2 || a.shape(0) != py::ssize_t(h) || a.shape(1) != py::ssize_t(w))
        throw std::invalid_argument(std::string(name) + " must have shape (" + std::to_string(h) + ", " +
                                    std::to_string(w) + ")");
    return a.data();
}

}  // namespace

void register_surface_measurement(py::module_& m) {
    using SM = SurfaceMeasurement;
    py::class_<SM, std::shared_ptr<SM>>(m, "SurfaceMeasurement")
        .def(py::init([](std::shared_ptr<Context> c, uint32_t width, uint32_t height, uint32_t levels,
                         float sigma_space_px, float sigma_depth_m, uint32_t radius_px, uint32_t filter_level) {
                 return std::make_shared<SM>(std::move(c), width, height, levels,
                                             BilateralParams{sigma_space_px, sigma_depth_m, radius_px}, filter_level);
             }),
             py::arg("context"), py::arg("width"), py::arg("height"), py::arg("levels"), py::arg("sigma_space_px"),
             py::arg("sigma_depth_m"), py::arg("radius_px"), py::arg("filter_level"))
        .def(
            "upload_depth_m",
            [](SM& s, const py::array_t<float, py::array::c_style>& depth_m) {
                s.upload_depth_m(image_data(s, depth_m, "depth_m"));
            },
            py::arg("depth_m"))
        .def(
            "upload_depth_raw",
            [](SM& s, const py::array_t<uint16_t, py::array::c_style>& raw, float scale, float lo, float hi) {
                s.upload_depth_raw(image_data(s, raw, "depth_raw"), scale, lo, hi);
            },
            py::arg("depth_raw"), py::arg("depth_scale"), py::arg("depth_min_m"), py::arg("depth_max_m"))
        .def("record", &SM::record, py::arg("stream"), py::arg("intrinsics_level0"), py::arg("map_levels"))
        .def_property_readonly("levels", &SM::levels)
        .def_property_readonly("filter_level", &SM::filter_level)
        .def("level_size", &SM::level_size, py::arg("level"))
        .def("raw_depth_m", &SM::raw_depth_m)
        .def("raw_depth_u16", &SM::raw_depth_u16)
        .def("depth", &SM::depth, py::arg("level"))
        .def("vertex_map", &SM::vertex_map, py::arg("level"))
        .def("normal_map", &SM::normal_map, py::arg("level"));
}

}  // namespace vkf::bindings
