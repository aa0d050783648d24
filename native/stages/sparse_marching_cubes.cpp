#include "sparse_marching_cubes.hpp"

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "buffer.hpp"
#include "command_stream.hpp"
#include "context.hpp"
#include "kernel.hpp"
#include "marching_cubes.hpp"

namespace vkf {
namespace {

// Mirrors the Push block of shaders/include/sparse_mc.glsl.
struct SparseMcPush {
    uint32_t block_count;
    uint32_t min_weight_raw;
    uint32_t has_color;
    uint32_t pad;
    float geom[4];  // voxel_m, 0, 0, 0
};
static_assert(sizeof(SparseMcPush) == 32);

constexpr uint32_t kRows = 64;            // rows per block (sparse_mc.glsl ROWS)
constexpr uint32_t kMaxWorkgroups = 512;  // each loops over the blocks with this stride

}  // namespace

SparseMarchingCubes::SparseMarchingCubes(std::shared_ptr<Context> context)
    : context_(std::move(context)),
      classify_(context_, "sparse_mc_classify", sizeof(SparseMcPush)),
      vertices_(context_, "sparse_mc_vertices", sizeof(SparseMcPush)),
      triangles_(context_, "sparse_mc_triangles", sizeof(SparseMcPush)),
      edges_(load_kernel(context_, "sparse_mc_edges", sizeof(SparseMcPush))),
      table_(make_case_table(context_)),
      scan_(context_, 1),
      output_(context_),
      stream_(std::make_unique<CommandStream>(context_)) {
    reserve_rows(1);
}

SparseMarchingCubes::~SparseMarchingCubes() = default;

void SparseMarchingCubes::reserve_rows(uint32_t blocks) {
    uint64_t rows = uint64_t(std::max<uint32_t>(blocks, 1)) * kRows;
    if (rows <= row_capacity_) return;
    rows_ = std::make_shared<Buffer>(context_, rows * 4, MemoryKind::Device, "sparse mc rows");
    cells_ = std::make_shared<Buffer>(context_, rows * 4, MemoryKind::Device, "sparse mc cells");
    row_first_ = std::make_shared<Buffer>(context_, rows * 4, MemoryKind::Device, "sparse mc row first");
    row_capacity_ = rows;
}

HostMesh SparseMarchingCubes::extract(const BlockMap& map, float min_weight) {
    const SparseDesc& d = map.desc();
    const uint32_t blocks = map.allocated();
    const std::vector<uint32_t> pages = map.pool_constants();
    stage_ms_.clear();
    if (blocks == 0) return output_.download({}, d.color);
    reserve_rows(blocks);
    scan_.reserve(blocks);
    SparseMcPush p{blocks, MarchingCubes::min_weight_raw(min_weight, d.max_weight), d.color ? 1u : 0u, 0,
                   {d.voxel_size_m, 0.0f, 0.0f, 0.0f}};
    const uint32_t groups = std::min(blocks, kMaxWorkgroups);
    std::vector<const Buffer*> classify{&map.keys(), &map.neighbors()};
    for (const Buffer* b : map.tsdf_bindings()) classify.push_back(b);
    classify.insert(classify.end(), {rows_.get(), cells_.get(), table_.get()});
    stream_->begin();
    stream_->begin_stage("mc_classify");
    stream_->dispatch(classify_(pages), classify, &p, sizeof(p), groups);
    stream_->barrier();
    stream_->begin_stage("mc_edges");
    stream_->dispatch(*edges_, {&map.keys(), &map.neighbors(), rows_.get(), cells_.get(), &scan_.counts()}, &p,
                      sizeof(p), groups);
    stream_->barrier();
    stream_->begin_stage("mc_scan");
    scan_.record(*stream_, blocks);
    stream_->end_stage();
    stream_->submit();
    stream_->wait();
    stage_ms_ = stream_->stage_ms();
    MeshCounts counts = scan_.totals();
    std::vector<uint32_t> block_first(uint64_t(blocks) * 2);
    scan_.counts().download(block_first.data(), block_first.size() * 4);
    if (counts.vertices == 0) {
        HostMesh empty = output_.download(counts, d.color);
        empty.block_first = std::move(block_first);
        return empty;
    }
    output_.reserve(counts);
    std::vector<const Buffer*> vertices{&map.keys(), &map.neighbors()};
    for (const Buffer* b : map.tsdf_bindings()) vertices.push_back(b);
    for (const Buffer* b : map.color_bindings()) vertices.push_back(b);
    vertices.insert(vertices.end(), {rows_.get(), &scan_.counts(), row_first_.get(), &output_.positions(),
                                     &output_.normals(), &output_.colors()});
    std::vector<const Buffer*> triangles{&map.keys(), &map.neighbors()};
    for (const Buffer* b : map.tsdf_bindings()) triangles.push_back(b);
    triangles.insert(triangles.end(), {rows_.get(), cells_.get(), &scan_.counts(), row_first_.get(),
                                       &output_.triangles(), table_.get()});
    stream_->begin();
    stream_->begin_stage("mc_vertices");
    stream_->dispatch(vertices_(pages), vertices, &p, sizeof(p), groups);
    stream_->barrier();
    stream_->begin_stage("mc_triangles");
    stream_->dispatch(triangles_(pages), triangles, &p, sizeof(p), groups);
    stream_->end_stage();
    stream_->submit();
    stream_->wait();
    for (const auto& [name, ms] : stream_->stage_ms()) stage_ms_[name] += ms;
    HostMesh mesh = output_.download(counts, d.color);
    mesh.block_first = std::move(block_first);
    return mesh;
}

}  // namespace vkf
