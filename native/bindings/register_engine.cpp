#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "../engine/buffer.hpp"
#include "../engine/command_stream.hpp"
#include "../engine/context.hpp"
#include "../engine/error.hpp"
#include "../engine/kernel.hpp"
#include "../engine/shader_library.hpp"
#include "../engine/validation_log.hpp"
#include "register.hpp"

namespace py = pybind11;

namespace vkf::bindings {
namespace {

py::dict device_dict(const DeviceInfo& d) {
    py::dict heaps_list;
    py::list heaps;
    for (const auto& h : d.heaps) {
        py::dict heap;
        heap["size_bytes"] = h.size_bytes;
        heap["device_local"] = h.device_local;
        heaps.append(heap);
    }
    py::dict limits;
    limits["max_storage_buffer_range"] = d.max_storage_buffer_range;
    limits["max_memory_allocation_size"] = d.max_memory_allocation_size;
    limits["max_push_constants_size"] = d.max_push_constants_size;
    limits["max_compute_work_group_count"] = d.max_compute_work_group_count;
    limits["max_compute_work_group_size"] = d.max_compute_work_group_size;
    limits["max_compute_work_group_invocations"] = d.max_compute_work_group_invocations;
    limits["max_per_stage_storage_buffers"] = d.max_per_stage_storage_buffers;
    limits["subgroup_size"] = d.subgroup_size;
    limits["timestamp_period_ns"] = d.timestamp_period_ns;
    py::dict out;
    out["index"] = d.index;
    out["name"] = d.name;
    out["type"] = d.type;
    out["driver"] = d.driver;
    out["driver_info"] = d.driver_info;
    out["api_version"] = d.api_version;
    out["vendor_id"] = d.vendor_id;
    out["device_id"] = d.device_id;
    out["limits"] = limits;
    out["heaps"] = heaps;
    out["subgroup_arithmetic"] = d.subgroup_arithmetic;
    out["timestamps"] = d.timestamps;
    out["has_transfer_queue"] = d.has_transfer_queue;
    out["suitable"] = d.suitable;
    out["selected"] = d.selected;
    out["rejected_reason"] = d.rejected_reason.empty() ? py::object(py::none()) : py::object(py::str(d.rejected_reason));
    return out;
}

py::list device_list(const std::vector<DeviceInfo>& infos) {
    py::list out;
    for (const auto& d : infos) out.append(device_dict(d));
    return out;
}

MemoryKind memory_kind(const std::string& name) {
    if (name == "device") return MemoryKind::Device;
    if (name == "upload") return MemoryKind::Upload;
    if (name == "readback") return MemoryKind::Readback;
    throw std::invalid_argument("memory kind must be 'device', 'upload' or 'readback', got '" + name + "'");
}

std::vector<uint32_t> words_of(const py::bytes& data) {
    std::string s = data;
    if (s.size() % 4 != 0) throw std::invalid_argument("SPIR-V size must be a multiple of 4 bytes");
    std::vector<uint32_t> words(s.size() / 4);
    std::copy(s.begin(), s.end(), reinterpret_cast<char*>(words.data()));
    return words;
}

void register_context(py::module_& m) {
    py::class_<Context, std::shared_ptr<Context>>(m, "Context")
        .def(py::init([](const std::string& device, bool validation) {
                 return std::make_shared<Context>(ContextOptions{device, validation});
             }),
             py::arg("device") = "", py::arg("validation") = false)
        .def_property_readonly("selected", [](const Context& c) { return device_dict(c.selected()); })
        .def_property_readonly("devices", [](const Context& c) { return device_list(c.devices()); })
        .def_property_readonly("validation", &Context::validation)
        .def_property_readonly("allocated_bytes", &Context::allocated_bytes);
    m.def("list_devices", [](const std::string& selector) { return device_list(Context::list_devices(selector)); },
          py::arg("selector") = "");
    m.def("validation_messages", &validation_messages);
    m.def("clear_validation_messages", &clear_validation_messages);
    m.def("shader_names", &shader_names);
}

void register_buffer(py::module_& m) {
    py::class_<Buffer, std::shared_ptr<Buffer>>(m, "Buffer")
        .def(py::init([](std::shared_ptr<Context> c, uint64_t size, const std::string& kind, const std::string& label) {
                 return std::make_shared<Buffer>(std::move(c), size, memory_kind(kind), label);
             }),
             py::arg("context"), py::arg("size_bytes"), py::arg("kind") = "device", py::arg("label") = "")
        .def_property_readonly("size", &Buffer::size)
        .def_property_readonly("label", &Buffer::label)
        .def_property_readonly("mappable", &Buffer::mappable)
        .def(
            "upload",
            [](Buffer& b, const py::array& data, uint64_t offset) {
                if (!(data.flags() & py::array::c_style))
                    throw std::invalid_argument("upload needs a C-contiguous array");
                b.upload(data.data(), static_cast<uint64_t>(data.nbytes()), offset);
            },
            py::arg("data"), py::arg("offset") = 0)
        .def(
            "download",
            [](const Buffer& b, uint64_t bytes, uint64_t offset) {
                py::array_t<uint8_t> out(static_cast<py::ssize_t>(bytes));
                b.download(out.mutable_data(), bytes, offset);
                return out;
            },
            py::arg("size_bytes"), py::arg("offset") = 0);
}

void register_kernel(py::module_& m) {
    py::class_<Kernel, std::shared_ptr<Kernel>>(m, "Kernel")
        .def(py::init(&load_kernel), py::arg("context"), py::arg("name"), py::arg("push_constant_bytes") = 0,
             py::arg("specialization") = std::vector<uint32_t>{})
        .def_static(
            "from_spirv",
            [](std::shared_ptr<Context> c, const std::string& name, const py::bytes& spirv, uint32_t push) {
                return std::make_shared<Kernel>(std::move(c), name, words_of(spirv), push);
            },
            py::arg("context"), py::arg("name"), py::arg("spirv"), py::arg("push_constant_bytes") = 0)
        .def_property_readonly("name", &Kernel::name)
        .def_property_readonly("buffer_count", &Kernel::buffer_count)
        .def_property_readonly("push_constant_bytes", &Kernel::push_constant_bytes)
        .def_property_readonly("local_size", &Kernel::local_size);
}

std::vector<const Buffer*> raw(const std::vector<std::shared_ptr<Buffer>>& buffers) {
    std::vector<const Buffer*> out;
    for (const auto& b : buffers) out.push_back(b.get());
    return out;
}

void register_stream(py::module_& m) {
    py::class_<CommandStream, std::shared_ptr<CommandStream>>(m, "CommandStream")
        .def(py::init([](std::shared_ptr<Context> c, uint32_t max_dispatches, uint32_t max_stages) {
                 return std::make_shared<CommandStream>(std::move(c), StreamLimits{max_dispatches, max_stages});
             }),
             py::arg("context"), py::arg("max_dispatches") = 512, py::arg("max_stages") = 64)
        .def("begin", &CommandStream::begin, py::call_guard<py::gil_scoped_release>())
        .def(
            "dispatch",
            [](CommandStream& s, const Kernel& k, const std::vector<std::shared_ptr<Buffer>>& buffers,
               const py::bytes& push, uint32_t gx, uint32_t gy, uint32_t gz) {
                std::string p = push;
                s.dispatch(k, raw(buffers), p.data(), static_cast<uint32_t>(p.size()), gx, gy, gz);
            },
            py::arg("kernel"), py::arg("buffers"), py::arg("push") = py::bytes(), py::arg("groups_x") = 1,
            py::arg("groups_y") = 1, py::arg("groups_z") = 1)
        .def(
            "dispatch_threads",
            [](CommandStream& s, const Kernel& k, const std::vector<std::shared_ptr<Buffer>>& buffers,
               const py::bytes& push, uint32_t tx, uint32_t ty, uint32_t tz) {
                std::string p = push;
                s.dispatch_threads(k, raw(buffers), p.data(), static_cast<uint32_t>(p.size()), tx, ty, tz);
            },
            py::arg("kernel"), py::arg("buffers"), py::arg("push") = py::bytes(), py::arg("threads_x") = 1,
            py::arg("threads_y") = 1, py::arg("threads_z") = 1)
        .def("barrier", &CommandStream::barrier)
        .def("copy", &CommandStream::copy, py::arg("src"), py::arg("dst"), py::arg("size_bytes"),
             py::arg("src_offset") = 0, py::arg("dst_offset") = 0)
        .def("fill", &CommandStream::fill, py::arg("dst"), py::arg("value"), py::arg("offset") = 0,
             py::arg("size_bytes") = VK_WHOLE_SIZE)
        .def("begin_stage", &CommandStream::begin_stage)
        .def("end_stage", &CommandStream::end_stage)
        .def("submit", &CommandStream::submit, py::call_guard<py::gil_scoped_release>())
        .def("wait", &CommandStream::wait, py::arg("timeout_ns") = 0, py::call_guard<py::gil_scoped_release>())
        .def_property_readonly("recording", &CommandStream::recording)
        .def_property_readonly("in_flight", &CommandStream::in_flight)
        .def_property_readonly("stage_ms", &CommandStream::stage_ms);
}

}  // namespace

void register_engine(py::module_& m) {
    static py::exception<VulkanError> vulkan_error(m, "VulkanError", PyExc_RuntimeError);
    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const VulkanError& e) {
            py::set_error(vulkan_error, e.what());
        } catch (const std::logic_error& e) {
            if (dynamic_cast<const std::invalid_argument*>(&e)) throw;
            py::set_error(PyExc_RuntimeError, e.what());
        }
    });
    register_context(m);
    register_buffer(m);
    register_kernel(m);
    register_stream(m);
}

}  // namespace vkf::bindings
