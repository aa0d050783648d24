#include "marching_cubes.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "buffer.hpp"
#include "command_stream.hpp"
#include "context.hpp"
#include "kernel.hpp"

namespace vkf {
namespace {

constexpr uint32_t kWordBits = 32;
constexpr uint32_t kScanBlock = 1024;
constexpr MeshCounts kInitialCapacity{1u << 16, 1u << 17};
constexpr uint64_t kTableBytes = 32 * 4 + 256 * 8;  // McTable of shaders/include/mc_table_buffer.glsl

uint32_t blocks(uint64_t n, uint32_t per) { return static_cast<uint32_t>((n + per - 1) / per); }

std::shared_ptr<Buffer> device_buffer(const std::shared_ptr<Context>& c, uint64_t bytes, const char* label) {
    return std::make_shared<Buffer>(c, std::max<uint64_t>(bytes, 16), MemoryKind::Device, label);
}

std::shared_ptr<Buffer> readback_buffer(const std::shared_ptr<Context>& c, uint64_t bytes, const char* label) {
    return std::make_shared<Buffer>(c, std::max<uint64_t>(bytes, 16), MemoryKind::Readback, label);
}

}  // namespace

MarchingCubes::MarchingCubes(std::shared_ptr<Context> context, const GridDesc& desc)
    : context_(std::move(context)), resolution_(desc.resolution) {
    words_x_ = blocks(resolution_[0], kWordBits);
    uint64_t words = uint64_t(words_x_) * resolution_[1] * resolution_[2];
    uint64_t range = context_->limits().maxStorageBufferRange;
    if (words == 0 || words * 16 > range)
        throw std::invalid_argument("marching cubes: a " + std::to_string(resolution_[0]) + "x" +
                                    std::to_string(resolution_[1]) + "x" + std::to_string(resolution_[2]) +
                                    " grid needs " + std::to_string(words) +
                                    " 32-voxel words; their flags exceed maxStorageBufferRange");
    word_count_ = static_cast<uint32_t>(words);
    uint64_t voxels = uint64_t(resolution_[0]) * resolution_[1] * resolution_[2];
    std::vector<uint32_t> slabs{static_cast<uint32_t>((voxels + VoxelGrid::kSlabVoxels - 1) / VoxelGrid::kSlabVoxels)};
    classify_ = load_kernel(context_, "marching_cubes_classify", sizeof(MarchingCubesPush), slabs);
    edges_ = load_kernel(context_, "marching_cubes_edges", sizeof(MarchingCubesPush));
    scan_ = load_kernel(context_, "marching_cubes_scan", sizeof(MarchingCubesScanPush));
    scan_add_ = load_kernel(context_, "marching_cubes_scan_add", sizeof(MarchingCubesScanPush));
    vertices_ = load_kernel(context_, "marching_cubes_vertices", sizeof(MarchingCubesPush), slabs);
    triangles_ = load_kernel(context_, "marching_cubes_triangles", sizeof(MarchingCubesPush), slabs);
    tables_ = load_kernel(context_, "marching_cubes_tables", 0);
    flags_ = device_buffer(context_, words * 16, "mc flags");
    valid_ = device_buffer(context_, words * 4, "mc valid cells");
    for (uint64_t n = words;; n = blocks(n, kScanBlock)) {
        level_sizes_.push_back(static_cast<uint32_t>(n));
        scan_levels_.push_back(device_buffer(context_, n * 8, "mc scan level"));
        if (n == 1 && level_sizes_.size() > 1) break;
    }
    totals_ = readback_buffer(context_, 8, "mc totals");
    table_ = device_buffer(context_, kTableBytes, "mc case table");
    allocate_outputs(kInitialCapacity);
    stream_ = std::make_unique<CommandStream>(context_);
    stream_->begin();
    stream_->dispatch(*tables_, {table_.get()}, nullptr, 0, 1);
    stream_->submit();
    stream_->wait();
}

MarchingCubes::~MarchingCubes() = default;

uint32_t MarchingCubes::min_weight_raw(float min_weight, float max_weight) {
    double ratio = std::clamp(double(min_weight) / double(max_weight), 0.0, 1.0);
    return static_cast<uint32_t>(std::floor(ratio * 65535.0));
}

void MarchingCubes::check_grid(const VoxelGrid& grid) const {
    if (grid.desc().resolution != resolution_)
        throw std::invalid_argument("marching cubes was built for another grid resolution");
}

MarchingCubesPush MarchingCubes::push(const VoxelGrid& grid, float min_weight) const {
    const GridDesc& d = grid.desc();
    MarchingCubesPush p{};
    p.origin_size = {d.origin_m[0], d.origin_m[1], d.origin_m[2], d.voxel_size_m};
    p.res = {resolution_[0], resolution_[1], resolution_[2], words_x_};
    p.word_count = word_count_;
    p.min_weight_raw = min_weight_raw(min_weight, d.max_weight);
    p.has_color = d.color ? 1u : 0u;
    return p;
}

void MarchingCubes::record_scan(CommandStream& stream) const {
    size_t levels = scan_levels_.size();
    for (size_t l = 0; l + 1 < levels; ++l) {
        MarchingCubesScanPush p{level_sizes_[l]};
        stream.dispatch(*scan_, {scan_levels_[l].get(), scan_levels_[l + 1].get()}, &p, sizeof(p),
                        blocks(level_sizes_[l], kScanBlock));
        stream.barrier();
    }
    for (size_t l = levels - 2; l-- > 0;) {
        MarchingCubesScanPush p{level_sizes_[l]};
        stream.dispatch(*scan_add_, {scan_levels_[l].get(), scan_levels_[l + 1].get()}, &p, sizeof(p),
                        blocks(level_sizes_[l], kScanBlock));
        stream.barrier();
    }
}

void MarchingCubes::record_count(CommandStream& stream, const VoxelGrid& grid, float min_weight) const {
    check_grid(grid);
    MarchingCubesPush p = push(grid, min_weight);
    std::vector<const Buffer*> b = grid.tsdf_bindings();
    b.insert(b.end(), {flags_.get(), valid_.get(), scan_levels_[0].get(), table_.get()});
    stream.begin_stage("mc_classify");
    stream.dispatch_threads(*classify_, b, &p, sizeof(p), word_count_);
    stream.barrier();
    stream.end_stage();
    stream.begin_stage("mc_edges");
    stream.dispatch_threads(*edges_, {flags_.get(), valid_.get(), scan_levels_[0].get()}, &p, sizeof(p), word_count_);
    stream.barrier();
    stream.end_stage();
    stream.begin_stage("mc_scan");
    record_scan(stream);
    stream.copy(*scan_levels_.back(), *totals_, 8);
    stream.end_stage();
}

MeshCounts MarchingCubes::read_counts() const {
    uint32_t t[2];
    totals_->download(t, sizeof(t));
    return {t[0], t[1]};
}

void MarchingCubes::allocate_outputs(const MeshCounts& c) {
    positions_ = readback_buffer(context_, uint64_t(c.vertices) * 12, "mc positions");
    normals_ = readback_buffer(context_, uint64_t(c.vertices) * 12, "mc normals");
    colors_ = readback_buffer(context_, uint64_t(c.vertices) * 4, "mc colours");
    triangles_out_ = readback_buffer(context_, uint64_t(c.triangles) * 12, "mc triangles");
    capacity_ = c;
}

void MarchingCubes::reserve(const MeshCounts& c) {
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
    allocate_outputs({grow(capacity_.vertices, c.vertices), grow(capacity_.triangles, c.triangles)});
}

void MarchingCubes::record_emit(CommandStream& stream, const VoxelGrid& grid, float min_weight) const {
    check_grid(grid);
    MarchingCubesPush p = push(grid, min_weight);
    std::vector<const Buffer*> v = grid.tsdf_bindings();
    std::vector<const Buffer*> colour = grid.color_bindings();
    v.insert(v.end(), colour.begin(), colour.end());
    v.insert(v.end(), {flags_.get(), scan_levels_[0].get(), positions_.get(), normals_.get(), colors_.get()});
    stream.begin_stage("mc_vertices");
    stream.dispatch_threads(*vertices_, v, &p, sizeof(p), word_count_);
    stream.end_stage();
    std::vector<const Buffer*> t = grid.tsdf_bindings();
    t.insert(t.end(), {flags_.get(), scan_levels_[0].get(), triangles_out_.get(), table_.get()});
    stream.begin_stage("mc_triangles");
    stream.dispatch_threads(*triangles_, t, &p, sizeof(p), word_count_);
    stream.end_stage();
}

HostMesh MarchingCubes::download(const MeshCounts& c, bool color) const {
    HostMesh m;
    m.positions.resize(size_t(c.vertices) * 3);
    m.normals.resize(size_t(c.vertices) * 3);
    m.triangles.resize(size_t(c.triangles) * 3);
    if (c.vertices == 0) return m;
    positions_->download(m.positions.data(), m.positions.size() * 4);
    normals_->download(m.normals.data(), m.normals.size() * 4);
    triangles_out_->download(m.triangles.data(), m.triangles.size() * 4);
    if (color) {
        m.colors.resize(c.vertices);
        colors_->download(m.colors.data(), m.colors.size() * 4);
    }
    return m;
}

HostMesh MarchingCubes::extract(const VoxelGrid& grid, float min_weight) {
    stage_ms_.clear();
    stream_->begin();
    record_count(*stream_, grid, min_weight);
    stream_->submit();
    stream_->wait();
    stage_ms_ = stream_->stage_ms();
    MeshCounts counts = read_counts();
    if (counts.vertices == 0) return download(counts, grid.desc().color);
    reserve(counts);
    stream_->begin();
    record_emit(*stream_, grid, min_weight);
    stream_->submit();
    stream_->wait();
    for (const auto& [name, ms] : stream_->stage_ms()) stage_ms_[name] += ms;
    return download(counts, grid.desc().color);
}

}  // namespace vkf
