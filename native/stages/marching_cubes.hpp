// Mesh extraction from a VoxelGrid by marching cubes (shaders/marching_cubes_*.comp): the TSDF
// zero level over voxel centres, one welded vertex per crossed voxel edge, triangles wound so that
// normals point to positive TSDF, cells with an unobserved corner (weight <= min_weight) skipped.
//
// Two submissions: record_count (classify, edges, scan; then read_counts waits for the totals),
// then record_emit into output buffers sized by reserve(). extract() does all of it. The sparse
// map's marching cubes (sparse_marching_cubes.hpp) shares the scan, the outputs and the tables.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "mesh_output.hpp"
#include "voxel_grid.hpp"

namespace vkf {

class Buffer;
class CommandStream;
class Context;
class Kernel;

// Mirrors the Push block of shaders/include/marching_cubes.glsl.
struct MarchingCubesPush {
    std::array<float, 4> origin_size;  // origin_m xyz, voxel_size_m
    std::array<uint32_t, 4> res;       // X, Y, Z, words_x
    uint32_t word_count;
    uint32_t min_weight_raw;
    uint32_t has_color;
    uint32_t pad;
};
static_assert(sizeof(MarchingCubesPush) == 48);

class MarchingCubes {
public:
    // Work buffers for grids of desc's resolution. Throws std::invalid_argument when the per-word
    // flags would exceed maxStorageBufferRange.
    MarchingCubes(std::shared_ptr<Context> context, const GridDesc& desc);
    ~MarchingCubes();

    // Unorm16 weight a voxel must exceed to count as observed (min_weight in the grid's units).
    static uint32_t min_weight_raw(float min_weight, float max_weight);

    void record_count(CommandStream& stream, const VoxelGrid& grid, float min_weight) const;
    // Totals of the last finished record_count submission.
    MeshCounts read_counts() const;
    // Grows the output buffers to hold `counts`; throws std::invalid_argument past
    // maxStorageBufferRange.
    void reserve(const MeshCounts& counts);
    void record_emit(CommandStream& stream, const VoxelGrid& grid, float min_weight) const;
    HostMesh download(const MeshCounts& counts, bool color) const;

    // Count, wait, reserve, emit, wait, download.
    HostMesh extract(const VoxelGrid& grid, float min_weight);
    // GPU ms of the last extract's stages: mc_classify, mc_edges, mc_scan (record_count),
    // mc_vertices, mc_triangles (record_emit).
    const std::map<std::string, double>& stage_ms() const { return stage_ms_; }

private:
    std::shared_ptr<Context> context_;
    std::array<uint32_t, 3> resolution_;
    uint32_t words_x_ = 0;
    uint32_t word_count_ = 0;
    std::shared_ptr<Kernel> classify_, edges_, vertices_, triangles_;
    std::shared_ptr<Buffer> flags_, valid_, table_;
    PrefixScan scan_;  // per-word (vertices, triangles) counts
    MeshOutput output_;
    std::unique_ptr<CommandStream> stream_;
    std::map<std::string, double> stage_ms_;

    MarchingCubesPush push(const VoxelGrid& grid, float min_weight) const;
    void check_grid(const VoxelGrid& grid) const;
};

}  // namespace vkf
