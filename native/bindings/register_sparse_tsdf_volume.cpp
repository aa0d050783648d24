#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "../engine/buffer.hpp"
#include "../engine/command_stream.hpp"
#include "../engine/context.hpp"
#include "../stages/sparse_tsdf_volume.hpp"
#include "numpy_util.hpp"
#include "stages.hpp"

namespace py = pybind11;

namespace vkf::bindings {
namespace {

template <typename T>
using Array = py::array_t<T, py::array::c_style | py::array::forcecast>;

void register_block_map(py::module_& m) {
    py::class_<SparseDesc>(m, "SparseDesc")
        .def(py::init<>())
        .def_readwrite("voxel_size_m", &SparseDesc::voxel_size_m)
        .def_readwrite("truncation_m", &SparseDesc::truncation_m)
        .def_readwrite("max_weight", &SparseDesc::max_weight)
        .def_readwrite("color", &SparseDesc::color)
        .def_readwrite("max_blocks", &SparseDesc::max_blocks)
        .def_readwrite("initial_blocks", &SparseDesc::initial_blocks)
        .def_readwrite("max_deferred", &SparseDesc::max_deferred)
        .def_readwrite("device_budget_bytes", &SparseDesc::device_budget_bytes)
        .def_readwrite("page_blocks", &SparseDesc::page_blocks);
    py::class_<IntegrationStats>(m, "IntegrationStats")
        .def_readonly("allocated", &IntegrationStats::allocated)
        .def_readonly("visible", &IntegrationStats::visible)
        .def_readonly("new_blocks", &IntegrationStats::new_blocks)
        .def_readonly("pool_full", &IntegrationStats::pool_full)
        .def_readonly("claims_full", &IntegrationStats::claims_full)
        .def_readonly("deferred_full", &IntegrationStats::deferred_full)
        .def_readonly("deferred_left", &IntegrationStats::deferred_left)
        .def_readonly("view_listed", &IntegrationStats::view_listed);
    py::class_<BlockMap, std::shared_ptr<BlockMap>>(m, "BlockMap")
        .def_property_readonly("desc", &BlockMap::desc)
        .def_property_readonly("capacity", &BlockMap::capacity)
        .def_property_readonly("page_count", &BlockMap::page_count)
        .def_property_readonly("page_blocks", &BlockMap::page_blocks)
        .def_property_readonly("max_capacity", &BlockMap::max_capacity)
        .def_property_readonly("allocated", &BlockMap::allocated)
        .def_property_readonly("memory_bytes", &BlockMap::memory_bytes)
        .def_property_readonly("slot_bytes", &BlockMap::slot_bytes)
        .def_property_readonly("fixed_bytes", &BlockMap::fixed_bytes)
        .def("download_last_frame", [](const BlockMap& b) { return rows(b.download_last_frame(), 1); })
        .def_property_readonly("table_entries", &BlockMap::table_entries)
        .def("download_keys", [](const BlockMap& b) { return rows(b.download_keys(), 3); })
        .def("download_tsdf", [](const BlockMap& b) { return rows(b.download_tsdf(), BlockMap::kBlockVoxels); })
        .def("download_color", [](const BlockMap& b) { return rows(b.download_color(), BlockMap::kBlockVoxels); })
        .def("download_table", [](const BlockMap& b) {
            std::vector<uint32_t> t(b.table_entries());
            b.table().download(t.data(), t.size() * 4);
            return rows(std::move(t), 1);
        })
        .def("download_neighbors", [](const BlockMap& b) {
            std::vector<uint32_t> n(uint64_t(b.allocated()) * BlockMap::kNeighbors);
            if (!n.empty()) b.neighbors().download(n.data(), n.size() * 4);
            return rows(std::move(n), BlockMap::kNeighbors);
        });
}

}  // namespace

void register_sparse_tsdf_volume(py::module_& m) {
    register_block_map(m);
    py::class_<SparseTsdfVolume, std::shared_ptr<SparseTsdfVolume>>(m, "SparseTsdfVolume")
        .def(py::init<std::shared_ptr<Context>, const SparseDesc&>(), py::arg("context"), py::arg("desc"))
        .def_property_readonly("desc", &SparseTsdfVolume::desc)
        .def_property_readonly("map", &SparseTsdfVolume::map)
        .def_property_readonly("last_stats", &SparseTsdfVolume::last_stats)
        .def_property_readonly("dropped_blocks", &SparseTsdfVolume::dropped_blocks)
        .def(
            "record_integrate",
            [](SparseTsdfVolume& v, CommandStream& s, std::shared_ptr<Buffer> depth, std::shared_ptr<Buffer> color,
               uint32_t w, uint32_t h, const std::array<float, 4>& intr, const std::array<float, 16>& T,
               Weighting weighting) { v.record_integrate(s, *depth, color.get(), w, h, intr, T, weighting); },
            py::arg("stream"), py::arg("depth_m"), py::arg("color"), py::arg("width"), py::arg("height"),
            py::arg("intrinsics"), py::arg("T_world_cam"), py::arg("weighting"))
        .def("finish_integration", &SparseTsdfVolume::finish_integration, py::call_guard<py::gil_scoped_release>())
        .def(
            "record_raycast",
            [](SparseTsdfVolume& v, CommandStream& s, RaycastTargets& t, const std::array<float, 4>& intr,
               const std::array<float, 16>& T, float min_depth_m, float max_depth_m, std::shared_ptr<Buffer> hint,
               float hint_window_m) {
                v.record_raycast(s, t, intr, T, min_depth_m, max_depth_m, hint.get(), hint_window_m);
            },
            py::arg("stream"), py::arg("targets"), py::arg("intrinsics"), py::arg("T_world_cam"),
            py::arg("min_depth_m"), py::arg("max_depth_m"), py::arg("hint_depth_m").none(true),
            py::arg("hint_window_m"))
        .def("record_render", &SparseTsdfVolume::record_render, py::arg("stream"), py::arg("targets"),
             py::arg("camera"), py::arg("mode"), py::arg("light_dir"), py::arg("headlight"))
        .def(
            "gather",
            [](SparseTsdfVolume& v, const std::array<int32_t, 3>& origin, const std::array<uint32_t, 3>& box,
               bool color) {
                std::vector<uint32_t> out;
                {
                    py::gil_scoped_release release;
                    out = v.gather(origin, box, color);
                }
                return rows(std::move(out), 1);
            },
            py::arg("origin"), py::arg("box"), py::arg("color"))
        .def("reset", &SparseTsdfVolume::reset, py::call_guard<py::gil_scoped_release>())
        .def(
            "upload",
            [](SparseTsdfVolume& v, const Array<int32_t>& keys, const Array<uint32_t>& tsdf,
               std::optional<Array<uint32_t>> color) {
                v.upload(to_vector(keys), to_vector(tsdf), color ? to_vector(*color) : std::vector<uint32_t>{});
            },
            py::arg("keys"), py::arg("tsdf"), py::arg("color").none(true))
        .def_property_readonly("frame", &SparseTsdfVolume::frame)
        .def_property_readonly("headroom", &SparseTsdfVolume::headroom)
        .def_property_readonly("max_new_per_frame", &SparseTsdfVolume::max_new_per_frame)
        .def("set_caller_makes_room", &SparseTsdfVolume::set_caller_makes_room, py::arg("on"))
        .def_property_readonly("room_needed", &SparseTsdfVolume::room_needed)
        .def("drop_refused", &SparseTsdfVolume::drop_refused)
        .def(
            "download_blocks",
            [](SparseTsdfVolume& v, const Array<uint32_t>& slots) {
                BlockData d;
                {
                    std::vector<uint32_t> s = to_vector(slots);
                    py::gil_scoped_release release;
                    d = v.map()->download_blocks(s);
                }
                bool color = v.desc().color;
                py::object c = color ? py::object(rows(std::move(d.color), BlockMap::kBlockVoxels)) : py::none();
                return py::make_tuple(rows(std::move(d.keys), 3), rows(std::move(d.tsdf), BlockMap::kBlockVoxels), c,
                                      rows(std::move(d.last_frame), 1));
            },
            py::arg("slots"))
        .def(
            "remove_blocks",
            [](SparseTsdfVolume& v, const Array<uint32_t>& slots) {
                std::vector<uint32_t> s = to_vector(slots);
                py::gil_scoped_release release;
                v.remove_blocks(s);
            },
            py::arg("slots"))
        .def(
            "insert_blocks",
            [](SparseTsdfVolume& v, const Array<int32_t>& keys, const Array<uint32_t>& tsdf,
               std::optional<Array<uint32_t>> color) {
                BlockData d;
                d.keys = to_vector(keys);
                d.tsdf = to_vector(tsdf);
                if (color) d.color = to_vector(*color);
                py::gil_scoped_release release;
                return v.insert_blocks(d);
            },
            py::arg("keys"), py::arg("tsdf"), py::arg("color").none(true))
        .def(
            "write_voxels",
            [](SparseTsdfVolume& v, const Array<uint32_t>& slots, const Array<uint32_t>& tsdf,
               std::optional<Array<uint32_t>> color) {
                std::vector<uint32_t> s = to_vector(slots), t = to_vector(tsdf),
                                      c = color ? to_vector(*color) : std::vector<uint32_t>{};
                py::gil_scoped_release release;
                v.write_voxels(s, t, c);
            },
            py::arg("slots"), py::arg("tsdf"), py::arg("color").none(true));
}

}  // namespace vkf::bindings
