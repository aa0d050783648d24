// Surface prediction (KinectFusion §3.4): what both maps share. The raycast output buffers, the
// look-at camera of renders and the shading pass (shaders/render.comp) that turns a raycast of
// either map into an image. The raycasts themselves are TsdfVolume::record_raycast
// (shaders/raycast.comp) and SparseTsdfVolume::record_raycast (shaders/sparse_raycast.comp).
//
// Poses are rigid 4x4 transforms given as 16 floats in row-major order (numpy's T.ravel()):
// p_world = T_world_cam * p_cam. Intrinsics are (fx, fy, cx, cy) in pixels, pixel centres at
// integer coordinates (shaders/include/camera.glsl). Map layout: shaders/include/maps.glsl.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

namespace vkf {

class Buffer;
class CommandStream;
class Context;
class Kernel;

// Output buffers of a raycast for one image size, allocated once; row-major, index = v * width + u.
struct RaycastTargets {
    // Throws std::invalid_argument for a zero width or height.
    RaycastTargets(std::shared_ptr<Context> context, uint32_t width, uint32_t height);

    uint32_t width = 0;
    uint32_t height = 0;
    std::shared_ptr<Buffer> vertex_w;  // vec4 world metres, w = 1 hit, all 0 miss
    std::shared_ptr<Buffer> normal_w;  // vec4 unit world normal, w = 1 hit, all 0 miss
    std::shared_ptr<Buffer> depth_m;   // float camera z metres, 0 miss
    std::shared_ptr<Buffer> voxel;     // uint index of the voxel holding the hit (grid / pool), ~0 miss
};

struct RenderTargets {
    RenderTargets(std::shared_ptr<Context> context, uint32_t width, uint32_t height);

    RaycastTargets raycast;
    std::shared_ptr<Buffer> image;     // uint RGBA8 (r in the low byte), row 0 = top, alpha 0 miss
    std::shared_ptr<Buffer> gl_depth;  // float OpenGL window depth in [0, 1], 1 miss
};

enum class RenderMode : uint32_t { Shaded = 0, Normals = 1, Color = 2 };

// A graphics look-at camera: x right, y up (towards `up`), looking from eye_m at target_m.
// No defaults of its own (vkfusion.maps.base.look_at sets every field); look_at_pinhole rejects
// fields left 0.
struct LookAtCamera {
    std::array<float, 3> eye_m{0.0f, 0.0f, 0.0f};
    std::array<float, 3> target_m{0.0f, 0.0f, 0.0f};
    std::array<float, 3> up{0.0f, 0.0f, 0.0f};
    float fov_y_deg = 0.0f;
    float near_m = 0.0f;
    float far_m = 0.0f;
};

struct Pinhole {
    std::array<float, 4> intrinsics;   // fx, fy, cx, cy
    std::array<float, 16> T_world_cam;  // row-major, vision camera (x right, y down, z forward)
};

// The vision pinhole camera whose rays are those of `camera` at width x height pixels.
// Throws std::invalid_argument for a degenerate camera (eye == target, up parallel, bad fov/clip).
Pinhole look_at_pinhole(const LookAtCamera& camera, uint32_t width, uint32_t height);

// Images are 1 to 65535 * 64 pixels (one-dimensional dispatches of 64 threads); raycasts at most
// 65535 per side. Throws std::invalid_argument otherwise.
void check_image(uint32_t width, uint32_t height);
void check_raycast_image(uint32_t width, uint32_t height);
// Throws std::invalid_argument when `buffer` holds fewer than `bytes` bytes.
void check_size(const Buffer& buffer, uint64_t bytes, const char* what);

// The shading pass of a render (shaders/render.comp) over a raycast already recorded into
// targets.raycast; tsdf / color: the four voxel bindings of the map (dense slabs or pool pages),
// `slab_count` of them in use, each of 2^slab_shift voxels.
class Shading {
public:
    Shading(std::shared_ptr<Context> context, uint32_t slab_count, uint32_t slab_shift);
    ~Shading();
    void record(CommandStream& stream, RenderTargets& targets, const LookAtCamera& camera, RenderMode mode,
                const std::array<float, 3>& light_dir, bool headlight, const std::vector<const Buffer*>& tsdf,
                const std::vector<const Buffer*>& color) const;

private:
    std::shared_ptr<Kernel> render_;
};

// Row-major 4x4 -> GLSL column-major mat4.
void to_column_major(const std::array<float, 16>& row_major, float* out);
// Inverse of a rigid row-major 4x4.
std::array<float, 16> rigid_inverse(const std::array<float, 16>& T);

}  // namespace vkf
