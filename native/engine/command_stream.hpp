// Records many dispatches, copies and barriers into one command buffer, submits once and waits
// only when the caller needs the results. Named stages are bracketed by timestamp queries; with
// VKFUSION_PROFILE=1 in the environment every dispatch is timed instead, as "stage/kernel".
#pragma once

#include <vulkan/vulkan.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace vkf {

class Buffer;
class Context;
class Kernel;

struct StreamLimits {
    uint32_t max_dispatches = 512;  // descriptor sets per submission
    uint32_t max_stages = 64;       // timestamped stages per submission
};

class CommandStream {
public:
    explicit CommandStream(std::shared_ptr<Context> context, StreamLimits limits = {});
    ~CommandStream();
    CommandStream(const CommandStream&) = delete;
    CommandStream& operator=(const CommandStream&) = delete;

    // Starts recording; waits for this stream's previous submission first if it is still running.
    // The recording starts with a barrier against all earlier work on the queue, so streams may
    // hand buffers to each other in submission order.
    void begin();
    // Binds `buffers` to bindings 0..n-1 and dispatches `groups` workgroups.
    void dispatch(const Kernel& kernel, const std::vector<const Buffer*>& buffers, const void* push,
                  uint32_t push_bytes, uint32_t groups_x, uint32_t groups_y = 1, uint32_t groups_z = 1);
    // Dispatches enough workgroups to cover `threads` invocations (the shader checks bounds).
    void dispatch_threads(const Kernel& kernel, const std::vector<const Buffer*>& buffers, const void* push,
                          uint32_t push_bytes, uint32_t threads_x, uint32_t threads_y = 1, uint32_t threads_z = 1);
    // Makes all earlier shader/transfer writes visible to all later shader/transfer access.
    void barrier();
    void copy(const Buffer& src, const Buffer& dst, uint64_t bytes, uint64_t src_offset = 0, uint64_t dst_offset = 0);
    void fill(const Buffer& dst, uint32_t value, uint64_t offset = 0, uint64_t bytes = VK_WHOLE_SIZE);
    void begin_stage(const std::string& name);
    void end_stage();
    // Ends recording and submits; does not wait.
    void submit();
    // Waits for the last submission; throws VulkanError on time-out or device loss.
    void wait(uint64_t timeout_ns = 0);
    bool recording() const { return recording_; }
    bool in_flight() const { return in_flight_; }
    // GPU milliseconds per stage name of the last finished submission (summed over repeats).
    std::map<std::string, double> stage_ms() const { return stage_ms_; }

private:
    std::shared_ptr<Context> context_;
    StreamLimits limits_;
    VkCommandPool pool_ = VK_NULL_HANDLE;
    VkCommandBuffer cmd_ = VK_NULL_HANDLE;
    VkFence fence_ = VK_NULL_HANDLE;
    VkDescriptorPool descriptors_ = VK_NULL_HANDLE;
    VkQueryPool queries_ = VK_NULL_HANDLE;
    bool recording_ = false;
    bool in_flight_ = false;
    uint32_t sets_used_ = 0;
    std::vector<std::string> stage_names_;
    bool stage_open_ = false;
    std::map<std::string, double> stage_ms_;
    bool profile_dispatches_ = false;  // VKFUSION_PROFILE=1
    std::string stage_;                // the open stage's name, for the dispatch names when profiling

    void require_recording(const char* what) const;
    // Orders this submission after everything earlier on the queue (other streams included).
    void record_submission_barrier();
    void read_timestamps();
    // Opens the timed interval number stage_names_.size() under `name`.
    void write_start(const std::string& name);
    void write_end();
};

}  // namespace vkf
