// The dense map: KinectFusion surface reconstruction (§3.3, TSDF integration) and surface
// prediction (§3.4, raycast; shared parts in surface_prediction.hpp) on a VoxelGrid, plus a
// graphics render of the volume. Work is recorded into a caller's CommandStream; nothing here
// waits. Poses and intrinsics as surface_prediction.hpp says.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "kernel.hpp"
#include "surface_prediction.hpp"
#include "voxel_grid.hpp"

namespace vkf {

class Buffer;
class CommandStream;
class Context;
class Kernel;

// Per-observation weight: 1, or |cos θ| / depth_m (θ between the viewing ray and the normal of the
// depth image; border pixels and pixels next to invalid depth give 0 and are skipped).
enum class Weighting : uint32_t { Constant = 0, CosDepth = 1 };

class TsdfVolume {
public:
    TsdfVolume(std::shared_ptr<Context> context, const GridDesc& desc);
    ~TsdfVolume();

    const GridDesc& desc() const { return grid_->desc(); }
    std::shared_ptr<VoxelGrid> grid() const { return grid_; }

    void record_reset(CommandStream& stream) const;
    // Narrow-band integration: marks the bricks the depth image can reach, lists them and updates
    // their voxels with -truncation <= sdf <= truncation (shaders/tsdf_integrate.comp).
    // depth_m: float[width * height] metres, 0 invalid (the raw depth of surface measurement).
    // color: uint[width * height] packed RGBA8 or nullptr; used only when the grid has colour.
    void record_integrate(CommandStream& stream, const Buffer& depth_m, const Buffer* color, uint32_t width,
                          uint32_t height, const std::array<float, 4>& intrinsics,
                          const std::array<float, 16>& T_world_cam, Weighting weighting) const;
    // Fills targets (sized for the image) with the predicted surface seen by the pinhole camera,
    // hits limited to camera z in [min_depth_m, max_depth_m]. hint_depth_m (optional, W*H floats):
    // the measured depth from this pose; each ray then searches only within hint_window_m of the
    // pixel's own hint, else the nearest in its 3x3 neighbourhood (raycast_hint.glsl). Images are at most 65535 per side.
    void record_raycast(CommandStream& stream, RaycastTargets& targets, const std::array<float, 4>& intrinsics,
                        const std::array<float, 16>& T_world_cam, float min_depth_m, float max_depth_m,
                        const Buffer* hint_depth_m = nullptr, float hint_window_m = 0.0f) const;
    // Raycasts the look-at camera (z in [near, far]) and shades it into targets.image/gl_depth.
    // light_dir: unit direction towards the light (world); headlight = light from the eye instead.
    void record_render(CommandStream& stream, RenderTargets& targets, const LookAtCamera& camera, RenderMode mode,
                       const std::array<float, 3>& light_dir, bool headlight) const;
    // Readback (waits): linear indices of the bricks the last integration visited, sorted.
    std::vector<uint32_t> download_integrated_bricks() const;

private:
    std::shared_ptr<Context> context_;
    std::shared_ptr<VoxelGrid> grid_;
    std::shared_ptr<Kernel> brick_mark_;
    std::shared_ptr<Kernel> brick_compact_;
    mutable KernelVariants integrate_;  // by slab count and the integration's options
    std::shared_ptr<Kernel> raycast_;
    Shading shading_;
    std::shared_ptr<Buffer> brick_marks_;  // uint per brick: 1 = the frame may change it
    std::shared_ptr<Buffer> brick_list_;   // uint per brick: linear indices of the marked bricks
    std::shared_ptr<Buffer> brick_count_;  // one uint: number of listed bricks
    std::shared_ptr<Buffer> no_hint_;      // bound in place of a depth hint (never read)
};

}  // namespace vkf
