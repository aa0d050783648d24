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

uint32_t blocks(uint64_t n, uint32_t per) { return static_cast<uint32_t>((n + per - 1) / per); }

std::shared_ptr<Buffer> device_buffer(const std::shared_ptr<Context>& c, uint64_t bytes, const char* label) {
    return std::make_shared<Buffer>(c, std::max<uint64_t>(bytes, 16), MemoryKind::Device, label);
}

uint64_t grid_words(const GridDesc& d) {
    return uint64_t(blocks(d.resolution[0], kWordBits)) * d.resolution[1] * d.resolution[2];
}

}  // namespace

MarchingCubes::MarchingCubes(std::shared_ptr<Context> context, const GridDesc& desc)
    : context_(std::move(context)),
      resolution_(desc.resolution),
      scan_(context_, grid_words(desc)),
      output_(context_) {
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
    vertices_ = load_kernel(context_, "marching_cubes_vertices", sizeof(MarchingCubesPush), slabs);
    triangles_ = load_kernel(context_, "marching_cubes_triangles", sizeof(MarchingCubesPush), slabs);
    flags_ = device_buffer(context_, words * 16, "mc flags");
    valid_ = device_buffer(context_, words * 4, "mc valid cells");
    table_ = make_case_table(context_);
    stream_ = std::make_unique<CommandStream>(context_);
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

void MarchingCubes::record_count(CommandStream& stream, const VoxelGrid& grid, float min_weight) const {
    check_grid(grid);
    MarchingCubesPush p = push(grid, min_weight);
    std::vector<const Buffer*> b = grid.tsdf_bindings();
    b.insert(b.end(), {flags_.get(), valid_.get(), &scan_.counts(), table_.get()});
    stream.begin_stage("mc_classify");
    stream.dispatch_threads(*classify_, b, &p, sizeof(p), word_count_);
    stream.barrier();
    stream.end_stage();
    stream.begin_stage("mc_edges");
    stream.dispatch_threads(*edges_, {flags_.get(), valid_.get(), &scan_.counts()}, &p, sizeof(p), word_count_);
    stream.barrier();
    stream.end_stage();
    stream.begin_stage("mc_scan");
    scan_.record(stream, word_count_);
    stream.end_stage();
}

MeshCounts MarchingCubes::read_counts() const { return scan_.totals(); }

void MarchingCubes::reserve(const MeshCounts& c) { output_.reserve(c); }

void MarchingCubes::record_emit(CommandStream& stream, const VoxelGrid& grid, float min_weight) const {
    check_grid(grid);
    MarchingCubesPush p = push(grid, min_weight);
    std::vector<const Buffer*> v = grid.tsdf_bindings();
    std::vector<const Buffer*> colour = grid.color_bindings();
    v.insert(v.end(), colour.begin(), colour.end());
    v.insert(v.end(), {flags_.get(), &scan_.counts(), &output_.positions(), &output_.normals(), &output_.colors()});
    stream.begin_stage("mc_vertices");
    stream.dispatch_threads(*vertices_, v, &p, sizeof(p), word_count_);
    stream.end_stage();
    std::vector<const Buffer*> t = grid.tsdf_bindings();
    t.insert(t.end(), {flags_.get(), &scan_.counts(), &output_.triangles(), table_.get()});
    stream.begin_stage("mc_triangles");
    stream.dispatch_threads(*triangles_, t, &p, sizeof(p), word_count_);
    stream.end_stage();
}

HostMesh MarchingCubes::download(const MeshCounts& c, bool color) const { return output_.download(c, color); }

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
