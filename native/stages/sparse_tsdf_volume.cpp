#include "sparse_tsdf_volume.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "buffer.hpp"
#include "command_stream.hpp"
#include "context.hpp"
#include "kernel.hpp"
#include "voxel_grid.hpp"

namespace vkf {
namespace {

struct RequestPush {
    float T_world_cam[16];
    float intr[4];
    float geom[4];            // voxel_m, truncation_m, 0, 0
    uint32_t image_frame[4];  // W, H, frame, table_mask
    uint32_t caps[4];         // claims_cap, deferred_cap, stat_out, 0
};
static_assert(sizeof(RequestPush) == 128);

struct RetryPush {
    uint32_t alloc[4];  // frame, table_mask, claims_cap, deferred_cap
    uint32_t lists[4];  // stat_in, stat_out, 0, 0
};
static_assert(sizeof(RetryPush) == 32);

struct ParamsPush {
    uint32_t params[4];
};
static_assert(sizeof(ParamsPush) == 16);

struct ListPush {
    float T_cam_world[16];
    float intr[4];
    float geom[4];         // voxel_m, 0, 0, 0
    uint32_t image_frame[4];  // W, H, frame, 0
};
static_assert(sizeof(ListPush) == 112);

struct IntegratePush {
    float T_cam_world[16];
    float intr[4];
    float geom[4];            // voxel_m, truncation_m, max_weight, 0
    uint32_t image[4];  // W, H, 0, 0
};
static_assert(sizeof(IntegratePush) == 112);

struct RangePush {
    float T_cam_world[16];
    float intr[4];
    float geom[4];      // voxel_m, near_m, far_m, 0
    uint32_t image[4];  // W, H, tiles_x, tiles_y
};
static_assert(sizeof(RangePush) == 112);

struct GatherPush {
    int32_t origin[4];
    uint32_t box[4];   // X, Y, Z, table_mask
    uint32_t fill[4];  // empty value, 0, 0, 0
};
static_assert(sizeof(GatherPush) == 48);

struct RaycastPush {
    float T_world_cam[16];
    float intr[4];
    float geom[4];      // voxel_m, truncation_m, min_depth_m, max_depth_m
    uint32_t image[4];  // W | H << 16, table_mask, flags, tiles_x
    float hint_window_m;
    float pad[3];
};
static_assert(sizeof(RaycastPush) == 128);

// Counters of shaders/include/block_stats.glsl and their byte offsets in the stats buffer.
constexpr uint32_t kStatVisible = 1, kStatClaims = 2, kStatDeferredA = 3, kStatDeferredB = 4, kStatNew = 5;
constexpr uint32_t kStatSlowTiles = 9, kStatViewListed = 10;
constexpr uint64_t stat_offset(uint32_t stat) { return uint64_t(stat) * 4; }
constexpr uint32_t kRetryRounds = 3;  // A -> B, B -> A, A -> B: the last round writes list B
constexpr uint32_t kLoopGroups = 32;  // workgroups of the kernels that loop over a list
constexpr uint32_t kListGroups = 64;  // workgroups of block_list (it loops over every allocated slot)
// Workgroups of sparse_tsdf_integrate (as tsdf_integrate: lavapipe pays per workgroup).
constexpr uint32_t kIntegrateGroups = 128;
constexpr uint32_t kRangeTile = 8;  // sparse_raycast.comp / block_range.comp RANGE_TILE
constexpr uint32_t kFlagCosDepth = 1, kFlagColor = 2;
constexpr uint32_t kRaycastHint = 1, kRaycastRange = 2;
constexpr uint32_t kMinHeadroom = 1024;  // blocks kept free ahead of the next frame

}  // namespace

SparseTsdfVolume::SparseTsdfVolume(std::shared_ptr<Context> context, const SparseDesc& desc)
    : context_(std::move(context)),
      map_(std::make_shared<BlockMap>(context_, desc)),
      request_(load_kernel(context_, "block_request", sizeof(RequestPush), {1, 0})),
      claim_(load_kernel(context_, "block_request", sizeof(RequestPush), {1, 1})),
      retry_(load_kernel(context_, "block_retry", sizeof(RetryPush))),
      publish_(load_kernel(context_, "block_publish", sizeof(ParamsPush))),
      neighbors_(load_kernel(context_, "block_neighbors", sizeof(ParamsPush))),
      insert_(load_kernel(context_, "block_insert", sizeof(ParamsPush))),
      list_(load_kernel(context_, "block_list", sizeof(ListPush))),
      range_(load_kernel(context_, "block_range", sizeof(RangePush))),
      integrate_(context_, "sparse_tsdf_integrate", sizeof(IntegratePush)),
      raycast_(context_, "sparse_raycast", sizeof(RaycastPush)),
      gather_(context_, "block_gather", sizeof(GatherPush)),
      no_hint_(std::make_shared<Buffer>(context_, 4, MemoryKind::Device, "sparse raycast no-hint")) {}

SparseTsdfVolume::~SparseTsdfVolume() = default;

uint32_t SparseTsdfVolume::pages() const { return std::max<uint32_t>(map_->page_count(), 1); }

void SparseTsdfVolume::record_publish(CommandStream& stream) {
    ParamsPush p{{frame_, map_->capacity(), map_->claims_capacity(), 0}};
    stream.dispatch(*publish_, {&map_->table(), &map_->keys(), &map_->last_frame(), &map_->stats(), &map_->claims(),
                                &map_->new_blocks()},
                    &p, sizeof(p), kLoopGroups);
    stream.barrier();
}

void SparseTsdfVolume::record_neighbors(CommandStream& stream) {
    ParamsPush p{{map_->table_entries() - 1, 0, 0, 0}};
    stream.dispatch(*neighbors_, {&map_->table(), &map_->keys(), &map_->neighbors(), &map_->stats(),
                                  &map_->new_blocks()},
                    &p, sizeof(p), kLoopGroups);
    stream.barrier();
}

void SparseTsdfVolume::record_allocation(CommandStream& stream, const Buffer& depth_m, uint32_t width,
                                         uint32_t height, const std::array<float, 4>& intrinsics,
                                         const std::array<float, 16>& T_world_cam) {
    const SparseDesc& d = map_->desc();
    const uint32_t mask = map_->table_entries() - 1;
    std::vector<const Buffer*> alloc{&map_->table(),  &map_->keys(),       &map_->last_frame(), &map_->stats(),
                                     &map_->claims(), &map_->deferred(0), &map_->entry_keys()};
    stream.fill(map_->stats(), 0, stat_offset(kStatVisible), stat_offset(kStatViewListed + 1) - stat_offset(kStatVisible));
    stream.barrier();
    RequestPush r{};
    to_column_major(T_world_cam, r.T_world_cam);
    std::copy(intrinsics.begin(), intrinsics.end(), r.intr);
    r.geom[0] = d.voxel_size_m;
    r.geom[1] = d.truncation_m;
    r.image_frame[0] = width;
    r.image_frame[1] = height;
    r.image_frame[2] = frame_;
    r.image_frame[3] = mask;
    r.caps[0] = map_->claims_capacity();
    r.caps[1] = map_->deferred_capacity();
    r.caps[2] = kStatDeferredA;
    std::vector<const Buffer*> request{&depth_m};
    request.insert(request.end(), alloc.begin(), alloc.end());
    request.push_back(&tile_buffer(width, height));
    stream.dispatch_threads(*request_, request, &r, sizeof(r), (width + 1) / 2, (height + 1) / 2);
    stream.barrier();
    stream.dispatch(*claim_, request, &r, sizeof(r), kLoopGroups);
    stream.barrier();
    record_publish(stream);
    for (uint32_t round = 0; round < kRetryRounds; ++round) {
        int in = round % 2, out = 1 - in;
        uint32_t stat_out = out ? kStatDeferredB : kStatDeferredA;
        stream.fill(map_->stats(), 0, stat_offset(kStatClaims), 4);
        stream.fill(map_->stats(), 0, stat_offset(stat_out), 4);
        stream.barrier();
        RetryPush p{{frame_, mask, map_->claims_capacity(), map_->deferred_capacity()},
                    {in ? kStatDeferredB : kStatDeferredA, stat_out, 0, 0}};
        std::vector<const Buffer*> retry{&map_->deferred(in)};
        retry.insert(retry.end(), alloc.begin(), alloc.end());
        retry[6] = &map_->deferred(out);
        stream.dispatch(*retry_, retry, &p, sizeof(p), kLoopGroups);
        stream.barrier();
        record_publish(stream);
    }
    record_neighbors(stream);
    ListPush l{};
    to_column_major(rigid_inverse(T_world_cam), l.T_cam_world);
    std::copy(intrinsics.begin(), intrinsics.end(), l.intr);
    l.geom[0] = d.voxel_size_m;
    l.image_frame[0] = width;
    l.image_frame[1] = height;
    l.image_frame[2] = frame_;
    stream.dispatch(*list_, {&map_->last_frame(), &map_->visible(), &map_->stats(), &map_->keys(), &depth_m}, &l,
                    sizeof(l), kListGroups);
    stream.barrier();
}

void SparseTsdfVolume::record_integrate(CommandStream& stream, const Buffer& depth_m, const Buffer* color,
                                        uint32_t width, uint32_t height, const std::array<float, 4>& intrinsics,
                                        const std::array<float, 16>& T_world_cam, Weighting weighting) {
    check_image(width, height);
    const uint64_t pixels = uint64_t(width) * height;
    check_size(depth_m, pixels * 4, "depth_m");
    if (color) check_size(*color, pixels * 4, "color");
    if (pending_)
        throw std::logic_error("SparseTsdfVolume: call finish_integration() after each integration's submission");
    if (frame_complete_) {
        ++frame_;
        frame_new_ = 0;
    }
    pending_ = true;
    const SparseDesc& d = map_->desc();
    stream.begin_stage("block_alloc");
    stream.barrier();
    record_allocation(stream, depth_m, width, height, intrinsics, T_world_cam);
    stream.begin_stage("tsdf_integrate");
    IntegratePush p{};
    to_column_major(rigid_inverse(T_world_cam), p.T_cam_world);
    std::copy(intrinsics.begin(), intrinsics.end(), p.intr);
    p.geom[0] = d.voxel_size_m;
    p.geom[1] = d.truncation_m;
    p.geom[2] = d.max_weight;
    p.image[0] = width;
    p.image[1] = height;
    const uint32_t flags = (weighting == Weighting::CosDepth ? kFlagCosDepth : 0) | (color && d.color ? kFlagColor : 0);
    std::vector<const Buffer*> buffers{&depth_m, color ? color : &depth_m, &map_->visible(), &map_->stats(),
                                       &map_->keys()};
    for (const Buffer* b : map_->tsdf_bindings()) buffers.push_back(b);
    for (const Buffer* b : map_->color_bindings()) buffers.push_back(b);
    stream.dispatch(integrate_(map_->pool_constants(flags)), buffers, &p, sizeof(p), kIntegrateGroups);
    stream.barrier();
    stream.copy(map_->stats(), map_->stats_readback(), BlockMap::kStats * 4);
    stream.end_stage();
}

bool SparseTsdfVolume::finish_integration() {
    if (!pending_) throw std::logic_error("SparseTsdfVolume::finish_integration without an integration");
    pending_ = false;
    stats_ = map_->read_stats();
    room_needed_ = 0;
    frame_new_ += stats_.new_blocks;
    bool retry = stats_.deferred_left > 0;
    if (stats_.deferred_full > 0) retry = map_->grow_deferred() || retry;  // the repeat makes them again
    // New blocks that found no room. pool_full counts distinct blocks; claims_full counts requests, and a
    // block whose claim was given back is requested again by its next pixel: bounded, growth stays near
    // doubling per round (the rounds repeat until everything fits).
    const uint64_t claimed = std::min<uint64_t>(stats_.claims_full, map_->capacity());
    const uint64_t refused = stats_.pool_full + claimed;
    if (refused > 0) {
        uint64_t needed = stats_.allocated + refused + refused / 4 + kMinHeadroom;
        uint32_t target = next_capacity(static_cast<uint32_t>(std::min<uint64_t>(needed, map_->max_capacity())));
        bool grown = false;
        while (target > map_->capacity() && !(grown = map_->grow(target)))
            target = map_->capacity() + (target - map_->capacity()) / 2;
        if (grown) {
            retry = true;
        } else if (caller_makes_room_) {
            room_needed_ = static_cast<uint32_t>(std::min<uint64_t>(refused, map_->capacity()));
            retry = true;  // the caller frees slots (or calls drop_refused) and repeats
        } else {
            dropped_ += refused;  // nothing more fits: those blocks stay unfused, reported
            retry = false;
        }
    }
    frame_complete_ = !retry;
    if (frame_complete_) end_frame();
    return frame_complete_;
}

void SparseTsdfVolume::end_frame() {
    // Requests a full deferred list dropped (counted on the GPU in STAT_DEFERRED_FULL): when no repeat
    // makes them again (the lists could not grow, or the pool is full and the frame ends here), they
    // stay unfused like the blocks the pool refused.
    dropped_ += stats_.deferred_full;
    if (frame_ > 1) max_new_per_frame_ = std::max(max_new_per_frame_, frame_new_);  // not the first view
    grow_ahead();
}

void SparseTsdfVolume::drop_refused() {
    if (pending_ || room_needed_ == 0) throw std::logic_error("SparseTsdfVolume::drop_refused without a refused frame");
    dropped_ += room_needed_;
    room_needed_ = 0;
    frame_complete_ = true;
    end_frame();
}

uint32_t SparseTsdfVolume::next_capacity(uint32_t needed) const {
    // At least double, but open no page beyond the one `needed` reaches: every page the pool spans
    // costs the kernels that select a page per voxel.
    const uint64_t page = map_->page_blocks();
    uint64_t target = std::max<uint64_t>(2 * uint64_t(map_->capacity()), needed);
    target = std::min(target, (uint64_t(needed) + page - 1) / page * page);
    return static_cast<uint32_t>(std::min<uint64_t>(target, map_->max_capacity()));
}

void SparseTsdfVolume::grow_ahead() {
    uint32_t headroom = std::max(kMinHeadroom, max_new_per_frame_);
    if (map_->capacity() - map_->allocated() >= headroom || map_->capacity() >= map_->max_capacity()) return;
    map_->grow(next_capacity(map_->allocated() + headroom));  // a failure shows as pool_full in the next frame
}

const Buffer& SparseTsdfVolume::tile_buffer(uint32_t width, uint32_t height) {
    auto key = std::make_pair(width, height);
    auto it = tiles_.find(key);
    if (it == tiles_.end()) {
        uint64_t tiles = uint64_t((width + 1) / 2) * ((height + 1) / 2);
        it = tiles_.emplace(key, std::make_shared<Buffer>(context_, tiles * 4, MemoryKind::Device, "request tiles"))
                 .first;
    }
    return *it->second;
}

const Buffer& SparseTsdfVolume::range_buffer(uint32_t width, uint32_t height) {
    auto key = std::make_pair(width, height);
    auto it = ranges_.find(key);
    if (it == ranges_.end()) {
        uint64_t tiles = uint64_t((width + kRangeTile - 1) / kRangeTile) * ((height + kRangeTile - 1) / kRangeTile);
        it = ranges_.emplace(key, std::make_shared<Buffer>(context_, tiles * 8, MemoryKind::Device, "block range"))
                 .first;
    }
    return *it->second;
}

void SparseTsdfVolume::record_raycast(CommandStream& stream, RaycastTargets& targets,
                                      const std::array<float, 4>& intrinsics, const std::array<float, 16>& T_world_cam,
                                      float min_depth_m, float max_depth_m, const Buffer* hint_depth_m,
                                      float hint_window_m) {
    check_raycast_image(targets.width, targets.height);
    if (hint_depth_m && !(hint_window_m > 0.0f))
        throw std::invalid_argument("hint_window_m must be > 0 when a depth hint is given");
    if (hint_depth_m) check_size(*hint_depth_m, uint64_t(targets.width) * targets.height * 4, "hint_depth_m");
    const SparseDesc& d = map_->desc();
    const uint32_t tiles_x = (targets.width + kRangeTile - 1) / kRangeTile;
    const Buffer& range = range_buffer(targets.width, targets.height);
    stream.begin_stage("raycast");
    stream.barrier();
    if (!hint_depth_m) {
        stream.fill(range, 0xffffffffu);
        stream.barrier();
        RangePush r{};
        to_column_major(rigid_inverse(T_world_cam), r.T_cam_world);
        std::copy(intrinsics.begin(), intrinsics.end(), r.intr);
        r.geom[0] = d.voxel_size_m;
        r.geom[1] = std::max(min_depth_m, 1e-4f);
        r.geom[2] = max_depth_m;
        r.image[0] = targets.width;
        r.image[1] = targets.height;
        r.image[2] = tiles_x;
        r.image[3] = (targets.height + kRangeTile - 1) / kRangeTile;
        stream.dispatch(*range_, {&map_->keys(), &map_->stats(), &range}, &r, sizeof(r), kLoopGroups);
        stream.barrier();
    }
    RaycastPush p{};
    to_column_major(T_world_cam, p.T_world_cam);
    std::copy(intrinsics.begin(), intrinsics.end(), p.intr);
    p.geom[0] = d.voxel_size_m;
    p.geom[1] = d.truncation_m;
    p.geom[2] = min_depth_m;
    p.geom[3] = max_depth_m;
    p.image[0] = targets.width | (targets.height << 16);
    p.image[1] = map_->table_entries() - 1;
    p.image[2] = hint_depth_m ? kRaycastHint : kRaycastRange;
    p.image[3] = tiles_x;
    p.hint_window_m = hint_depth_m ? hint_window_m : 0.0f;
    std::vector<const Buffer*> buffers{targets.vertex_w.get(), targets.normal_w.get(), targets.depth_m.get(),
                                       targets.voxel.get(),    &map_->table(),         &map_->keys(),
                                       &map_->neighbors()};
    for (const Buffer* b : map_->tsdf_bindings()) buffers.push_back(b);
    buffers.push_back(hint_depth_m ? hint_depth_m : no_hint_.get());
    buffers.push_back(&range);
    stream.dispatch_threads(raycast_(map_->pool_constants()), buffers, &p, sizeof(p), targets.width, targets.height);
    stream.end_stage();
}

void SparseTsdfVolume::record_render(CommandStream& stream, RenderTargets& targets, const LookAtCamera& camera,
                                     RenderMode mode, const std::array<float, 3>& light_dir, bool headlight) {
    const RaycastTargets& rc = targets.raycast;
    Pinhole pin = look_at_pinhole(camera, rc.width, rc.height);
    if (mode == RenderMode::Color && !map_->desc().color)
        throw std::invalid_argument("mode 'color' needs a map with colour");
    record_raycast(stream, targets.raycast, pin.intrinsics, pin.T_world_cam, camera.near_m, camera.far_m);
    auto& shading = shading_[pages() - 1];
    if (!shading) shading = std::make_unique<Shading>(context_, pages(), map_->page_shift());
    shading->record(stream, targets, camera, mode, light_dir, headlight, map_->tsdf_bindings(),
                    map_->color_bindings());
}

std::vector<uint32_t> SparseTsdfVolume::gather(const std::array<int32_t, 3>& origin,
                                               const std::array<uint32_t, 3>& box, bool color) {
    if (color && !map_->desc().color) throw std::invalid_argument("this map has no colour");
    uint64_t slice = uint64_t(box[0]) * box[1];
    if (slice == 0 || box[2] == 0) throw std::invalid_argument("the region must have at least one voxel");
    const uint64_t chunk_voxels = uint64_t(65535) * 64;  // one dispatch of 64-thread workgroups
    if (slice > chunk_voxels) throw std::invalid_argument("a region's x-y slice must hold at most 4194240 voxels");
    uint32_t slices = static_cast<uint32_t>(std::max<uint64_t>(1, chunk_voxels / slice));
    std::vector<uint32_t> out(slice * box[2]);
    auto staging = std::make_shared<Buffer>(context_, std::min<uint64_t>(slices, box[2]) * slice * 4,
                                            MemoryKind::Readback, "block gather");
    CommandStream stream(context_);
    for (uint32_t z = 0; z < box[2]; z += slices) {
        uint32_t n = std::min(slices, box[2] - z);
        GatherPush p{{origin[0], origin[1], origin[2] + int32_t(z), 0},
                     {box[0], box[1], n, map_->table_entries() - 1},
                     {color ? VoxelGrid::kEmptyColor : VoxelGrid::kEmptyVoxel, 0, 0, 0}};
        std::vector<const Buffer*> buffers{staging.get(), &map_->table(), &map_->keys()};
        for (const Buffer* b : color ? map_->color_bindings() : map_->tsdf_bindings()) buffers.push_back(b);
        stream.begin();
        stream.dispatch_threads(gather_(map_->pool_constants()), buffers, &p, sizeof(p), static_cast<uint32_t>(slice * n));
        stream.submit();
        stream.wait();
        staging->download(out.data() + slice * z, slice * n * 4);
    }
    return out;
}

void SparseTsdfVolume::reset() {
    if (pending_) throw std::logic_error("SparseTsdfVolume::reset while an integration awaits finish_integration()");
    map_->clear();
    frame_ = 0;
    frame_complete_ = true;
    max_new_per_frame_ = 0;
    dropped_ = 0;
    stats_ = IntegrationStats{};
}

void SparseTsdfVolume::upload(const std::vector<int32_t>& keys, const std::vector<uint32_t>& tsdf,
                              const std::vector<uint32_t>& color) {
    reset();
    map_->upload(keys, tsdf, color);
    rebuild(0, false);
}

void SparseTsdfVolume::rebuild(uint32_t first, bool clear_index) {
    // Hashes slots [first, allocated) (block_insert) and links them (block_neighbors); with
    // clear_index the table and the neighbourhood are emptied first (a rebuild of every slot).
    const uint32_t n = map_->allocated();
    CommandStream stream(context_);
    stream.begin();
    if (clear_index) {
        stream.fill(map_->table(), BlockMap::kEmptyEntry);
        stream.fill(map_->neighbors(), BlockMap::kNoBlock);
    }
    stream.fill(map_->stats(), n, 0, 4);  // STAT_USED
    stream.fill(map_->stats(), n - first, stat_offset(kStatNew), 4);
    stream.barrier();
    ParamsPush p{{map_->table_entries() - 1, first, 0, 0}};
    stream.dispatch(*insert_, {&map_->table(), &map_->keys(), &map_->stats(), &map_->new_blocks()}, &p, sizeof(p),
                    kLoopGroups);
    stream.barrier();
    record_neighbors(stream);
    stream.submit();
    stream.wait();
    stats_.allocated = n;
}

uint32_t SparseTsdfVolume::headroom() const { return std::max(kMinHeadroom, max_new_per_frame_); }

void SparseTsdfVolume::remove_blocks(const std::vector<uint32_t>& slots) {
    if (pending_) throw std::logic_error("SparseTsdfVolume::remove_blocks while an integration awaits finish_integration()");
    const uint32_t n = map_->allocated();
    std::vector<char> gone(n, 0);
    for (uint32_t s : slots) {
        if (s >= n || gone[s]) throw std::invalid_argument("remove_blocks: slots must be distinct allocated slots");
        gone[s] = 1;
    }
    const uint32_t keep = n - static_cast<uint32_t>(slots.size());
    std::vector<std::pair<uint32_t, uint32_t>> moves;
    uint32_t from = keep;
    for (uint32_t hole = 0; hole < keep; ++hole) {
        if (!gone[hole]) continue;
        while (gone[from]) ++from;
        moves.emplace_back(from++, hole);
    }
    map_->compact(moves, keep);
    rebuild(0, true);
}

bool SparseTsdfVolume::insert_blocks(const BlockData& blocks) {
    if (pending_) throw std::logic_error("SparseTsdfVolume::insert_blocks while an integration awaits finish_integration()");
    const uint32_t first = map_->allocated();
    if (!map_->write_blocks(blocks, 2 * frame_)) return false;  // as requested in the last frame
    rebuild(first, false);
    return true;
}

void SparseTsdfVolume::write_voxels(const std::vector<uint32_t>& slots, const std::vector<uint32_t>& tsdf,
                                    const std::vector<uint32_t>& color) {
    if (pending_) throw std::logic_error("SparseTsdfVolume::write_voxels while an integration awaits finish_integration()");
    map_->write_voxels(slots, tsdf, color);
}

}  // namespace vkf
