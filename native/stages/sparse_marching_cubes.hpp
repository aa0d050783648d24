// Mesh extraction from the sparse map (a BlockMap) by marching cubes over its allocated blocks
// (shaders/sparse_mc_*.comp, layout in shaders/include/sparse_mc.glsl): the same surface rules as
// MarchingCubes (TSDF zero level over voxel centres, one welded vertex per crossed voxel edge,
// triangles wound so that normals point to positive TSDF, cells with an unobserved corner
// skipped); cells that straddle blocks read their neighbours, so seams weld and a closed surface
// comes out watertight. Two submissions: classify, edges, scan of the per-block counts; then
// vertices and triangles into outputs sized from the totals.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include "block_map.hpp"
#include "kernel.hpp"
#include "mesh_output.hpp"

namespace vkf {

class Buffer;
class CommandStream;
class Context;
class Kernel;

class SparseMarchingCubes {
public:
    explicit SparseMarchingCubes(std::shared_ptr<Context> context);
    ~SparseMarchingCubes();

    // The mesh of `map`'s allocated blocks; min_weight in the map's weight units (a corner with
    // weight <= min_weight is unobserved). Waits twice.
    HostMesh extract(const BlockMap& map, float min_weight);
    // GPU ms of the last extract's stages: mc_classify, mc_edges, mc_scan, mc_vertices, mc_triangles.
    const std::map<std::string, double>& stage_ms() const { return stage_ms_; }

private:
    std::shared_ptr<Context> context_;
    KernelVariants classify_, vertices_, triangles_;  // by page count
    std::shared_ptr<Kernel> edges_;
    std::shared_ptr<Buffer> table_, rows_, cells_, row_first_;
    uint64_t row_capacity_ = 0;
    PrefixScan scan_;
    MeshOutput output_;
    std::unique_ptr<CommandStream> stream_;
    std::map<std::string, double> stage_ms_;

    void reserve_rows(uint32_t blocks);
};

}  // namespace vkf
