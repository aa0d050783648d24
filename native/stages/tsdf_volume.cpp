#include "tsdf_volume.hpp"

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

struct BrickMarkPush {
    float T_world_cam[16];
    float intr[4];
    float grid[4];
    uint32_t res_width[4];
    uint32_t height;
    float truncation_m;
    float pad[2];
};
static_assert(sizeof(BrickMarkPush) == 128);

struct BrickCompactPush {
    float T_cam_world[16];
    float intr[4];
    float grid[4];        // origin_m xyz, voxel_m
    uint32_t bricks[4];   // BX, BY, BZ, brick count
    uint32_t image[4];    // W, H, 0, 0
};
static_assert(sizeof(BrickCompactPush) == 128);

struct IntegratePush {
    float T_cam_world[16];
    float intr[4];
    float grid[4];
    uint32_t res[4];  // X, Y, Z, 0
    uint32_t image[2];
    float truncation_m;
    float max_weight;
};
static_assert(sizeof(IntegratePush) == 128);

struct RaycastPush {
    float T_world_cam[16];
    float intr[4];
    float grid[4];
    uint32_t res_size[4];  // X, Y, Z, W | H << 16
    float hint_window_m;
    float truncation_m;
    float min_depth_m;
    float max_depth_m;
};
static_assert(sizeof(RaycastPush) == 128);

constexpr uint32_t kFlagCosDepth = 1;
constexpr uint32_t kFlagColor = 2;
// Workgroups of tsdf_integrate; each loops over the listed bricks with this stride (lavapipe pays
// per workgroup: of 64..4096, 128 was fastest on the 7-Scenes kitchen).
constexpr uint64_t kIntegrateGroups = 128;

void grid_push(const GridDesc& d, float* grid, uint32_t* res) {
    for (int a = 0; a < 3; ++a) {
        grid[a] = d.origin_m[a];
        res[a] = d.resolution[a];
    }
    grid[3] = d.voxel_size_m;
}

}  // namespace

TsdfVolume::TsdfVolume(std::shared_ptr<Context> context, const GridDesc& desc)
    : context_(std::move(context)),
      grid_(std::make_shared<VoxelGrid>(context_, desc)),
      brick_mark_(load_kernel(context_, "tsdf_brick_mark", sizeof(BrickMarkPush), {grid_->slab_count()})),
      brick_compact_(load_kernel(context_, "tsdf_brick_compact", sizeof(BrickCompactPush), {grid_->slab_count()})),
      integrate_(context_, "tsdf_integrate", sizeof(IntegratePush)),
      raycast_(load_kernel(context_, "raycast", sizeof(RaycastPush), {grid_->slab_count()})),
      shading_(context_, grid_->slab_count(), VoxelGrid::kSlabShift),
      brick_marks_(std::make_shared<Buffer>(context_, grid_->brick_count() * 4, MemoryKind::Device,
                                            "tsdf brick marks")),
      brick_list_(std::make_shared<Buffer>(context_, grid_->brick_count() * 4, MemoryKind::Device,
                                           "tsdf brick list")),
      brick_count_(std::make_shared<Buffer>(context_, 4, MemoryKind::Device, "tsdf brick count")),
      no_hint_(std::make_shared<Buffer>(context_, 4, MemoryKind::Device, "raycast no-hint")) {}

TsdfVolume::~TsdfVolume() = default;

void TsdfVolume::record_reset(CommandStream& stream) const { grid_->record_clear(stream); }

void TsdfVolume::record_integrate(CommandStream& stream, const Buffer& depth_m, const Buffer* color,
                                  uint32_t width, uint32_t height, const std::array<float, 4>& intrinsics,
                                  const std::array<float, 16>& T_world_cam, Weighting weighting) const {
    check_image(width, height);
    const uint64_t pixels = uint64_t(width) * height;
    check_size(depth_m, pixels * 4, "depth_m");
    if (color) check_size(*color, pixels * 4, "color");
    const GridDesc& d = grid_->desc();
    IntegratePush p{};
    to_column_major(rigid_inverse(T_world_cam), p.T_cam_world);
    std::copy(intrinsics.begin(), intrinsics.end(), p.intr);
    grid_push(d, p.grid, p.res);
    const uint32_t flags = (weighting == Weighting::CosDepth ? kFlagCosDepth : 0) | (color && d.color ? kFlagColor : 0);
    p.image[0] = width;
    p.image[1] = height;
    p.truncation_m = d.truncation_m;
    p.max_weight = d.max_weight;
    BrickMarkPush mark{};
    to_column_major(T_world_cam, mark.T_world_cam);
    std::copy(intrinsics.begin(), intrinsics.end(), mark.intr);
    grid_push(d, mark.grid, mark.res_width);
    mark.res_width[3] = width;
    mark.height = height;
    mark.truncation_m = d.truncation_m;
    const uint64_t bricks = grid_->brick_count();
    BrickCompactPush compact{};
    std::copy(std::begin(p.T_cam_world), std::end(p.T_cam_world), compact.T_cam_world);
    std::copy(intrinsics.begin(), intrinsics.end(), compact.intr);
    std::copy(std::begin(p.grid), std::end(p.grid), compact.grid);
    const std::array<uint32_t, 3> brick_res = grid_->brick_resolution();
    std::copy(brick_res.begin(), brick_res.end(), compact.bricks);
    compact.bricks[3] = static_cast<uint32_t>(bricks);
    compact.image[0] = width;
    compact.image[1] = height;

    std::vector<const Buffer*> buffers{&depth_m, color ? color : &depth_m, brick_list_.get(), brick_count_.get()};
    for (const Buffer* b : grid_->tsdf_bindings()) buffers.push_back(b);
    for (const Buffer* b : grid_->color_bindings()) buffers.push_back(b);
    buffers.push_back(&grid_->brick_flags());
    stream.begin_stage("tsdf_integrate");
    stream.barrier();
    stream.fill(*brick_marks_, 0);
    stream.fill(*brick_count_, 0);
    stream.barrier();
    stream.dispatch_threads(*brick_mark_, {&depth_m, brick_marks_.get()}, &mark, sizeof(mark), (width + 1) / 2,
                            (height + 1) / 2);
    stream.barrier();
    stream.dispatch_threads(*brick_compact_, {brick_marks_.get(), brick_list_.get(), brick_count_.get(), &depth_m,
                                              &grid_->brick_flags()},
                            &compact, sizeof(compact), compact.bricks[3]);
    stream.barrier();
    stream.dispatch(integrate_({grid_->slab_count(), flags}), buffers, &p, sizeof(p),
                    static_cast<uint32_t>(std::min(bricks, kIntegrateGroups)));
    stream.end_stage();
}

std::vector<uint32_t> TsdfVolume::download_integrated_bricks() const {
    uint32_t count = 0;
    brick_count_->download(&count, 4);
    std::vector<uint32_t> out(count);
    if (count) brick_list_->download(out.data(), uint64_t(count) * 4);
    std::sort(out.begin(), out.end());
    return out;
}

void TsdfVolume::record_raycast(CommandStream& stream, RaycastTargets& targets, const std::array<float, 4>& intrinsics,
                                const std::array<float, 16>& T_world_cam, float min_depth_m, float max_depth_m,
                                const Buffer* hint_depth_m, float hint_window_m) const {
    check_raycast_image(targets.width, targets.height);
    if (hint_depth_m && !(hint_window_m > 0.0f))
        throw std::invalid_argument("hint_window_m must be > 0 when a depth hint is given");
    if (hint_depth_m) check_size(*hint_depth_m, uint64_t(targets.width) * targets.height * 4, "hint_depth_m");
    const GridDesc& d = grid_->desc();
    RaycastPush p{};
    to_column_major(T_world_cam, p.T_world_cam);
    std::copy(intrinsics.begin(), intrinsics.end(), p.intr);
    grid_push(d, p.grid, p.res_size);
    p.res_size[3] = targets.width | (targets.height << 16);
    p.hint_window_m = hint_depth_m ? hint_window_m : 0.0f;
    p.truncation_m = d.truncation_m;
    p.min_depth_m = min_depth_m;
    p.max_depth_m = max_depth_m;
    std::vector<const Buffer*> buffers{targets.vertex_w.get(), targets.normal_w.get(), targets.depth_m.get()};
    for (const Buffer* b : grid_->tsdf_bindings()) buffers.push_back(b);
    buffers.push_back(&grid_->brick_flags());
    buffers.push_back(hint_depth_m ? hint_depth_m : no_hint_.get());
    buffers.push_back(targets.voxel.get());
    stream.begin_stage("raycast");
    stream.barrier();
    stream.dispatch_threads(*raycast_, buffers, &p, sizeof(p), targets.width, targets.height);
    stream.end_stage();
}

void TsdfVolume::record_render(CommandStream& stream, RenderTargets& targets, const LookAtCamera& camera,
                               RenderMode mode, const std::array<float, 3>& light_dir, bool headlight) const {
    const RaycastTargets& rc = targets.raycast;
    Pinhole pin = look_at_pinhole(camera, rc.width, rc.height);
    if (mode == RenderMode::Color && !grid_->desc().color)
        throw std::invalid_argument("mode 'color' needs a volume with colour");
    record_raycast(stream, targets.raycast, pin.intrinsics, pin.T_world_cam, camera.near_m, camera.far_m);
    shading_.record(stream, targets, camera, mode, light_dir, headlight, grid_->tsdf_bindings(),
                    grid_->color_bindings());
}

}  // namespace vkf
