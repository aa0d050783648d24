#include <pybind11/stl.h>

#include "../engine/buffer.hpp"
#include "../engine/command_stream.hpp"
#include "../engine/context.hpp"
#include "../stages/surface_prediction.hpp"
#include "../stages/tsdf_volume.hpp"
#include "stages.hpp"

namespace py = pybind11;

namespace vkf::bindings {
namespace {

void register_targets(py::module_& m) {
    py::class_<RaycastTargets, std::shared_ptr<RaycastTargets>>(m, "RaycastTargets")
        .def(py::init<std::shared_ptr<Context>, uint32_t, uint32_t>(), py::arg("context"), py::arg("width"),
             py::arg("height"))
        .def_readonly("width", &RaycastTargets::width)
        .def_readonly("height", &RaycastTargets::height)
        .def_readonly("vertex_w", &RaycastTargets::vertex_w)
        .def_readonly("normal_w", &RaycastTargets::normal_w)
        .def_readonly("depth_m", &RaycastTargets::depth_m);
    py::class_<RenderTargets, std::shared_ptr<RenderTargets>>(m, "RenderTargets")
        .def(py::init<std::shared_ptr<Context>, uint32_t, uint32_t>(), py::arg("context"), py::arg("width"),
             py::arg("height"))
        .def_property_readonly("raycast", [](const RenderTargets& t) { return t.raycast; })
        .def_readonly("image", &RenderTargets::image)
        .def_readonly("gl_depth", &RenderTargets::gl_depth);
}

void register_camera(py::module_& m) {
    py::enum_<Weighting>(m, "Weighting").value("constant", Weighting::Constant).value("cos_depth", Weighting::CosDepth);
    py::enum_<RenderMode>(m, "RenderMode")
        .value("shaded", RenderMode::Shaded)
        .value("normals", RenderMode::Normals)
        .value("color", RenderMode::Color);
    py::class_<LookAtCamera>(m, "LookAtCamera")
        .def(py::init<>())
        .def_readwrite("eye_m", &LookAtCamera::eye_m)
        .def_readwrite("target_m", &LookAtCamera::target_m)
        .def_readwrite("up", &LookAtCamera::up)
        .def_readwrite("fov_y_deg", &LookAtCamera::fov_y_deg)
        .def_readwrite("near_m", &LookAtCamera::near_m)
        .def_readwrite("far_m", &LookAtCamera::far_m);
    m.def("look_at_pinhole", [](const LookAtCamera& c, uint32_t w, uint32_t h) {
        Pinhole p = look_at_pinhole(c, w, h);
        return py::make_tuple(p.intrinsics, p.T_world_cam);
    });
}

}  // namespace

void register_tsdf_volume(py::module_& m) {
    register_targets(m);
    register_camera(m);
    py::class_<TsdfVolume, std::shared_ptr<TsdfVolume>>(m, "TsdfVolume")
        .def(py::init<std::shared_ptr<Context>, const GridDesc&>(), py::arg("context"), py::arg("desc"))
        .def_property_readonly("desc", &TsdfVolume::desc)
        .def_property_readonly("grid", &TsdfVolume::grid)
        .def("record_reset", &TsdfVolume::record_reset, py::arg("stream"))
        .def(
            "record_integrate",
            [](const TsdfVolume& v, CommandStream& s, std::shared_ptr<Buffer> depth, std::shared_ptr<Buffer> color,
               uint32_t w, uint32_t h, const std::array<float, 4>& intr, const std::array<float, 16>& T,
               Weighting weighting) { v.record_integrate(s, *depth, color.get(), w, h, intr, T, weighting); },
            py::arg("stream"), py::arg("depth_m"), py::arg("color"), py::arg("width"), py::arg("height"),
            py::arg("intrinsics"), py::arg("T_world_cam"), py::arg("weighting"))
        .def(
            "record_raycast",
            [](const TsdfVolume& v, CommandStream& s, RaycastTargets& t, const std::array<float, 4>& intr,
               const std::array<float, 16>& T, float min_depth_m, float max_depth_m, std::shared_ptr<Buffer> hint,
               float hint_window_m) {
                v.record_raycast(s, t, intr, T, min_depth_m, max_depth_m, hint.get(), hint_window_m);
            },
            py::arg("stream"), py::arg("targets"), py::arg("intrinsics"), py::arg("T_world_cam"),
            py::arg("min_depth_m"), py::arg("max_depth_m"), py::arg("hint_depth_m").none(true),
            py::arg("hint_window_m"))
        .def("download_integrated_bricks", &TsdfVolume::download_integrated_bricks,
             py::call_guard<py::gil_scoped_release>())
        .def("record_render", &TsdfVolume::record_render, py::arg("stream"), py::arg("targets"), py::arg("camera"),
             py::arg("mode"), py::arg("light_dir"), py::arg("headlight"));
}

}  // namespace vkf::bindings
