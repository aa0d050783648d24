#include "mesh_output.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "buffer.hpp"
#include "command_stream.hpp"
#include "context.hpp"
#include "kernel.hpp"

namespace vkf {
namespace {

constexpr uint32_t kScanBlock = 1024;
constexpr MeshCounts kInitialCapacity{1u << 16, 1u << 17};

uint32_t blocks(uint64_t n, uint32_t per) { return static_cast<uint32_t>((n + per - 1) / per); }

std::shared_ptr<Buffer> device_buffer(const std::shared_ptr<Context>& c, uint64_t bytes, const char* label) {
    return std::make_shared<Buffer>(c, std::max<uint64_t>(bytes, 16), MemoryKind::Device, label);
}

std::shared_ptr<Buffer> readback_buffer(const std::shared_ptr<Context>& c, uint64_t bytes, const char* label) {
    return std::make_shared<Buffer>(c, std::max<uint64_t>(bytes, 16), MemoryKind::Readback, label);
}

}  // namespace

std::shared_ptr<Buffer> make_case_table(const std::shared_ptr<Context>& context) {
    constexpr uint64_t kTableBytes = 32 * 4 + 256 * 8;  // McTable of shaders/include/mc_table_buffer.glsl
    auto table = device_buffer(context, kTableBytes, "mc case table");
    auto kernel = load_kernel(context, "marching_cubes_tables", 0);
    CommandStream stream(context);
    stream.begin();
    stream.dispatch(*kernel, {table.get()}, nullptr, 0, 1);
    stream.submit();
    stream.wait();
    return table;
}

PrefixScan::PrefixScan(std::shared_ptr<Context> context, uint64_t count)
    : context_(std::move(context)),
      scan_(load_kernel(context_, "marching_cubes_scan", sizeof(MarchingCubesScanPush))),
      scan_add_(load_kernel(context_, "marching_cubes_scan_add", sizeof(MarchingCubesScanPush))),
      totals_(readback_buffer(context_, 8, "mc totals")) {
    reserve(count);
}

PrefixScan::~PrefixScan() = default;

void PrefixScan::reserve(uint64_t count) {
    count = std::max<uint64_t>(count, 1);
    if (count <= reserved_) return;
    levels_.clear();
    for (uint64_t n = count;; n = blocks(n, kScanBlock)) {
        levels_.push_back(device_buffer(context_, n * 8, "mc scan level"));
        if (n == 1 && levels_.size() > 1) break;
    }
    reserved_ = count;
}

void PrefixScan::record(CommandStream& stream, uint32_t count) const {
    if (count > reserved_) throw std::invalid_argument("PrefixScan::record past the reserved count");
    std::vector<uint32_t> sizes;
    for (uint64_t n = std::max<uint32_t>(count, 1); sizes.size() < levels_.size(); n = blocks(n, kScanBlock))
        sizes.push_back(static_cast<uint32_t>(n));
    size_t levels = levels_.size();
    for (size_t l = 0; l + 1 < levels; ++l) {
        MarchingCubesScanPush p{l == 0 ? count : sizes[l]};
        stream.dispatch(*scan_, {levels_[l].get(), levels_[l + 1].get()}, &p, sizeof(p), blocks(sizes[l], kScanBlock));
        stream.barrier();
    }
    for (size_t l = levels - 2; l-- > 0;) {
        MarchingCubesScanPush p{l == 0 ? count : sizes[l]};
        stream.dispatch(*scan_add_, {levels_[l].get(), levels_[l + 1].get()}, &p, sizeof(p),
                        blocks(sizes[l], kScanBlock));
        stream.barrier();
    }
    stream.copy(*levels_.back(), *totals_, 8);
}

MeshCounts PrefixScan::totals() const {
    uint32_t t[2];
    totals_->download(t, sizeof(t));
    return {t[0], t[1]};
}

MeshOutput::MeshOutput(std::shared_ptr<Context> context) : context_(std::move(context)) {
    allocate(kInitialCapacity);
}

MeshOutput::~MeshOutput() = default;

void MeshOutput::allocate(const MeshCounts& c) {
    positions_ = readback_buffer(context_, uint64_t(c.vertices) * 12, "mc positions");
    normals_ = readback_buffer(context_, uint64_t(c.vertices) * 12, "mc normals");
    colors_ = readback_buffer(context_, uint64_t(c.vertices) * 4, "mc colours");
    triangles_ = readback_buffer(context_, uint64_t(c.triangles) * 12, "mc triangles");
    capacity_ = c;
}

void MeshOutput::reserve(const MeshCounts& c) {
    uint64_t range = context_->limits().maxStorageBufferRange;
    if (uint64_t(c.vertices) * 12 > range || uint64_t(c.triangles) * 12 > range)
        throw std::invalid_argument("marching cubes: a mesh of " + std::to_string(c.vertices) + " vertices and " +
                                    std::to_string(c.triangles) + " triangles needs 12-byte arrays over " +
                                    "maxStorageBufferRange (" + std::to_string(range) + " bytes)");
    if (c.vertices <= capacity_.vertices && c.triangles <= capacity_.triangles) return;
    auto grow = [&](uint32_t have, uint32_t need) {
        uint64_t g = std::max<uint64_t>(have, uint64_t(need) + need / 4);
        return static_cast<uint32_t>(std::min<uint64_t>(g, range / 12));
    };
    allocate({grow(capacity_.vertices, c.vertices), grow(capacity_.triangles, c.triangles)});
}

HostMesh MeshOutput::download(const MeshCounts& c, bool color) const {
    HostMesh m;
    m.positions.resize(size_t(c.vertices) * 3);
    m.normals.resize(size_t(c.vertices) * 3);
    m.triangles.resize(size_t(c.triangles) * 3);
    if (c.vertices == 0) return m;
    positions_->download(m.positions.data(), m.positions.size() * 4);
    normals_->download(m.normals.data(), m.normals.size() * 4);
    triangles_->download(m.triangles.data(), m.triangles.size() * 4);
    if (color) {
        m.colors.resize(c.vertices);
        colors_->download(m.colors.data(), m.colors.size() * 4);
    }
    return m;
}

}  // namespace vkf
