// What the dense and the sparse marching cubes share: the prefix sum of per-word (dense) or
// per-block (sparse) (vertices, triangles) counts, and the output arrays with their readback.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

namespace vkf {

class Buffer;
class CommandStream;
class Context;
class Kernel;

struct MarchingCubesScanPush {
    uint32_t count;
};
static_assert(sizeof(MarchingCubesScanPush) == 4);

struct MeshCounts {
    uint32_t vertices = 0;
    uint32_t triangles = 0;
};

// Host copy of a mesh: positions in metres and unit normals (3 floats per vertex), colours packed
// RGBA8 (empty without colour), triangles (3 vertex indices each). The sparse extraction also
// gives each block slot's first vertex and first triangle (2 per slot; the block's vertices and
// triangles run to the next slot's).
struct HostMesh {
    std::vector<float> positions;
    std::vector<float> normals;
    std::vector<uint32_t> colors;
    std::vector<uint32_t> triangles;
    std::vector<uint32_t> block_first;
};

// The marching-cubes case table in a device buffer (shaders/include/mc_table_buffer.glsl), filled
// by marching_cubes_tables.comp (waits once).
std::shared_ptr<Buffer> make_case_table(const std::shared_ptr<Context>& context);

// Exclusive prefix sum (shaders/marching_cubes_scan*.comp) of uvec2 counts in place, with the
// totals copied to a readback buffer.
class PrefixScan {
public:
    PrefixScan(std::shared_ptr<Context> context, uint64_t count);
    ~PrefixScan();
    // Makes room for `count` entries (a larger count re-creates the buffers; contents are lost).
    void reserve(uint64_t count);
    const Buffer& counts() const { return *levels_[0]; }
    // Records the scan of the first `count` (<= reserved) entries and the copy of their totals.
    void record(CommandStream& stream, uint32_t count) const;
    // Totals of the last finished recorded scan.
    MeshCounts totals() const;

private:
    std::shared_ptr<Context> context_;
    std::shared_ptr<Kernel> scan_, scan_add_;
    std::vector<std::shared_ptr<Buffer>> levels_;  // [0] = the counts, last = 1 total
    uint64_t reserved_ = 0;
    std::shared_ptr<Buffer> totals_;
};

// The output arrays of an extraction (readback memory), grown as meshes need.
class MeshOutput {
public:
    explicit MeshOutput(std::shared_ptr<Context> context);
    ~MeshOutput();
    // Grows the arrays to hold `counts`; throws std::invalid_argument past maxStorageBufferRange.
    void reserve(const MeshCounts& counts);
    const Buffer& positions() const { return *positions_; }
    const Buffer& normals() const { return *normals_; }
    const Buffer& colors() const { return *colors_; }
    const Buffer& triangles() const { return *triangles_; }
    HostMesh download(const MeshCounts& counts, bool color) const;

private:
    std::shared_ptr<Context> context_;
    std::shared_ptr<Buffer> positions_, normals_, colors_, triangles_;
    MeshCounts capacity_;

    void allocate(const MeshCounts& capacity);
};

}  // namespace vkf
