// Bindings of vkf::Icp: numpy poses/intrinsics -> IcpParams, result -> numpy; no logic.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "../engine/buffer.hpp"
#include "../engine/command_stream.hpp"
#include "../engine/context.hpp"
#include "../stages/icp.hpp"
#include "stages.hpp"

namespace py = pybind11;

namespace vkf::bindings {
namespace {

using Pose = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::array<double, 16> pose_of(const Pose& T, const char* name) {
    if (T.ndim() != 2 || T.shape(0) != 4 || T.shape(1) != 4)
        throw std::invalid_argument(std::string(name) + " must be a 4x4 matrix");
    std::array<double, 16> out{};
    std::copy(T.data(), T.data() + 16, out.begin());
    return out;
}

IcpParams params_of(const Pose& T_est, const Pose& T_model, const Pose& T_reference,
                    const std::array<float, 4>& intrinsics, float distance_threshold_m, float angle_threshold_deg,
                    bool photometric, float intensity_huber) {
    IcpParams p;
    p.T_world_cam_est = pose_of(T_est, "T_world_cam_est");
    p.T_world_cam_model = pose_of(T_model, "T_world_cam_model");
    p.T_world_cam_reference = pose_of(T_reference, "T_world_cam_reference");
    p.intrinsics = intrinsics;
    p.distance_threshold_m = distance_threshold_m;
    p.angle_threshold_deg = angle_threshold_deg;
    p.photometric = photometric;
    p.intensity_huber = intensity_huber;
    return p;
}

}  // namespace

void register_icp(py::module_& m) {
    m.attr("ICP_TERMS") = kIcpTerms;
    py::class_<Icp, std::shared_ptr<Icp>>(m, "Icp")
        .def(py::init<std::shared_ptr<Context>, uint32_t, uint32_t, uint32_t, bool, bool, uint32_t, float, float,
                      uint32_t>(),
             py::arg("context"), py::arg("width"), py::arg("height"), py::arg("levels"), py::arg("use_subgroups"),
             py::arg("noise_weights"), py::arg("model_level"), py::arg("photometric_weight_m"),
             py::arg("max_intensity_difference"), py::arg("band_shift"))
        .def_property_readonly("has_photometric", &Icp::has_photometric)
        .def_property_readonly("levels", &Icp::levels)
        .def_property_readonly("model_level", &Icp::model_level)
        .def_property_readonly("uses_subgroups", &Icp::uses_subgroups)
        .def("level_size", &Icp::level_size, py::arg("level"))
        .def("record_model_pyramid", &Icp::record_model_pyramid, py::arg("stream"), py::arg("model_vertex"),
             py::arg("model_normal"), py::arg("max_spread_m"))
        .def(
            "record_reduce",
            [](Icp& icp, CommandStream& stream, uint32_t level, const Buffer& live_vertex, const Buffer& live_normal,
               const Pose& T_est, const Pose& T_model, const Pose& T_reference, const std::array<float, 4>& intrinsics,
               float distance_m, float angle_deg, bool photometric, float intensity_huber) {
                icp.record_reduce(stream, level, live_vertex, live_normal,
                                  params_of(T_est, T_model, T_reference, intrinsics, distance_m, angle_deg,
                                            photometric, intensity_huber));
            },
            py::arg("stream"), py::arg("level"), py::arg("live_vertex"), py::arg("live_normal"),
            py::arg("T_world_cam_est"), py::arg("T_world_cam_model"), py::arg("T_world_cam_reference"),
            py::arg("intrinsics"), py::arg("distance_threshold_m"), py::arg("angle_threshold_deg"),
            py::arg("photometric"), py::arg("intensity_huber"))
        .def("read_result",
             [](const Icp& icp) {
                 auto r = icp.read_result();
                 return py::array_t<float>(static_cast<py::ssize_t>(r.size()), r.data());
             })
        .def("record_intensity", &Icp::record_intensity, py::arg("stream"), py::arg("colour"), py::arg("levels"))
        .def("record_reference", &Icp::record_reference, py::arg("stream"), py::arg("levels"))
        .def("live_intensity", &Icp::live_intensity, py::arg("level"))
        .def("reference_intensity", &Icp::reference_intensity, py::arg("level"))
        .def("record_downsample", &Icp::record_downsample, py::arg("stream"), py::arg("src_vertex"),
             py::arg("src_normal"), py::arg("src_width"), py::arg("src_height"), py::arg("dst_vertex"),
             py::arg("dst_normal"), py::arg("max_spread_m"))
        .def(
            "record_transform",
            [](const Icp& icp, CommandStream& stream, const Buffer& src_vertex, const Buffer& src_normal,
               const Pose& T, uint32_t pixels, const Buffer& dst_vertex, const Buffer& dst_normal) {
                icp.record_transform(stream, src_vertex, src_normal, pose_of(T, "T"), pixels, dst_vertex, dst_normal);
            },
            py::arg("stream"), py::arg("src_vertex"), py::arg("src_normal"), py::arg("T"), py::arg("pixels"),
            py::arg("dst_vertex"), py::arg("dst_normal"));
}

}  // namespace vkf::bindings
