#include "command_stream.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

#include "buffer.hpp"
#include "context.hpp"
#include "error.hpp"
#include "kernel.hpp"

namespace vkf {
namespace {

constexpr uint32_t kMaxBindingsPerSet = 16;

uint32_t groups_for(uint32_t threads, uint32_t local) { return (threads + local - 1) / local; }

}  // namespace

CommandStream::CommandStream(std::shared_ptr<Context> context, StreamLimits limits)
    : context_(std::move(context)), limits_(limits) {
    const char* profile = std::getenv("VKFUSION_PROFILE");
    profile_dispatches_ = profile && std::strcmp(profile, "1") == 0;
    if (profile_dispatches_) limits_.max_stages = std::max(limits_.max_stages, limits_.max_dispatches);
    VkDevice device = context_->device();
    VkCommandPoolCreateInfo pool{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pool.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pool.queueFamilyIndex = context_->compute_family();
    VKF_CHECK(vkCreateCommandPool(device, &pool, nullptr, &pool_));
    VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    alloc.commandPool = pool_;
    alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    alloc.commandBufferCount = 1;
    VKF_CHECK(vkAllocateCommandBuffers(device, &alloc, &cmd_));
    VkFenceCreateInfo fence{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    VKF_CHECK(vkCreateFence(device, &fence, nullptr, &fence_));

    VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, limits_.max_dispatches * kMaxBindingsPerSet};
    VkDescriptorPoolCreateInfo dp{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    dp.maxSets = limits_.max_dispatches;
    dp.poolSizeCount = 1;
    dp.pPoolSizes = &size;
    VKF_CHECK(vkCreateDescriptorPool(device, &dp, nullptr, &descriptors_));

    if (context_->selected().timestamps) {
        VkQueryPoolCreateInfo q{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
        q.queryType = VK_QUERY_TYPE_TIMESTAMP;
        q.queryCount = 2 * limits_.max_stages;
        VKF_CHECK(vkCreateQueryPool(device, &q, nullptr, &queries_));
    }
}

CommandStream::~CommandStream() {
    VkDevice device = context_->device();
    if (in_flight_) vkWaitForFences(device, 1, &fence_, VK_TRUE, kDefaultTimeoutNs);
    if (queries_) vkDestroyQueryPool(device, queries_, nullptr);
    vkDestroyDescriptorPool(device, descriptors_, nullptr);
    vkDestroyFence(device, fence_, nullptr);
    vkDestroyCommandPool(device, pool_, nullptr);
}

void CommandStream::require_recording(const char* what) const {
    if (!recording_) throw std::logic_error(std::string("CommandStream::") + what + " outside begin()/submit()");
}

void CommandStream::begin() {
    if (recording_) throw std::logic_error("CommandStream::begin while already recording");
    if (in_flight_) wait();
    VkDevice device = context_->device();
    VKF_CHECK(vkResetDescriptorPool(device, descriptors_, 0));
    VKF_CHECK(vkResetCommandBuffer(cmd_, 0));
    VkCommandBufferBeginInfo info{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    info.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    VKF_CHECK(vkBeginCommandBuffer(cmd_, &info));
    if (queries_) vkCmdResetQueryPool(cmd_, queries_, 0, 2 * limits_.max_stages);
    record_submission_barrier();
    sets_used_ = 0;
    stage_names_.clear();
    stage_open_ = false;
    stage_.clear();
    recording_ = true;
}

void CommandStream::dispatch(const Kernel& kernel, const std::vector<const Buffer*>& buffers, const void* push,
                             uint32_t push_bytes, uint32_t gx, uint32_t gy, uint32_t gz) {
    require_recording("dispatch");
    if (buffers.size() != kernel.buffer_count())
        throw std::invalid_argument("kernel '" + kernel.name() + "' takes " + std::to_string(kernel.buffer_count()) +
                                    " buffers, got " + std::to_string(buffers.size()));
    if (buffers.size() > kMaxBindingsPerSet)
        throw std::invalid_argument("kernel '" + kernel.name() + "' binds more than 16 buffers");
    if (push_bytes != kernel.push_constant_bytes())
        throw std::invalid_argument("kernel '" + kernel.name() + "' takes " +
                                    std::to_string(kernel.push_constant_bytes()) + " push-constant bytes, got " +
                                    std::to_string(push_bytes));
    const auto& max_groups = context_->selected().max_compute_work_group_count;
    if (gx > max_groups[0] || gy > max_groups[1] || gz > max_groups[2])
        throw std::invalid_argument("kernel '" + kernel.name() + "': workgroup count exceeds the device limit");
    if (gx == 0 || gy == 0 || gz == 0) return;
    if (sets_used_ == limits_.max_dispatches)
        throw std::invalid_argument("more than " + std::to_string(limits_.max_dispatches) +
                                    " dispatches in one submission; raise StreamLimits::max_dispatches");
    VkDevice device = context_->device();
    VkDescriptorSetLayout layout = kernel.set_layout();
    VkDescriptorSetAllocateInfo alloc{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    alloc.descriptorPool = descriptors_;
    alloc.descriptorSetCount = 1;
    alloc.pSetLayouts = &layout;
    VkDescriptorSet set = VK_NULL_HANDLE;
    if (!buffers.empty()) {
        VKF_CHECK(vkAllocateDescriptorSets(device, &alloc, &set));
        ++sets_used_;
        std::vector<VkDescriptorBufferInfo> infos(buffers.size());
        std::vector<VkWriteDescriptorSet> writes(buffers.size());
        for (size_t i = 0; i < buffers.size(); ++i) {
            infos[i] = {buffers[i]->handle(), 0, VK_WHOLE_SIZE};
            writes[i] = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
            writes[i].dstSet = set;
            writes[i].dstBinding = static_cast<uint32_t>(i);
            writes[i].descriptorCount = 1;
            writes[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
            writes[i].pBufferInfo = &infos[i];
        }
        vkUpdateDescriptorSets(device, static_cast<uint32_t>(writes.size()), writes.data(), 0, nullptr);
    }
    vkCmdBindPipeline(cmd_, VK_PIPELINE_BIND_POINT_COMPUTE, kernel.pipeline());
    if (set) vkCmdBindDescriptorSets(cmd_, VK_PIPELINE_BIND_POINT_COMPUTE, kernel.layout(), 0, 1, &set, 0, nullptr);
    if (push_bytes) vkCmdPushConstants(cmd_, kernel.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes, push);
    const bool timed = profile_dispatches_ && queries_;
    if (timed) write_start(stage_ + "/" + kernel.name());
    vkCmdDispatch(cmd_, gx, gy, gz);
    if (timed) write_end();
}

void CommandStream::dispatch_threads(const Kernel& kernel, const std::vector<const Buffer*>& buffers,
                                     const void* push, uint32_t push_bytes, uint32_t tx, uint32_t ty, uint32_t tz) {
    const auto& local = kernel.local_size();
    dispatch(kernel, buffers, push, push_bytes, groups_for(tx, local[0]), groups_for(ty, local[1]),
             groups_for(tz, local[2]));
}

void CommandStream::record_submission_barrier() {
    VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    b.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_HOST_WRITE_BIT;
    b.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                      VK_ACCESS_TRANSFER_WRITE_BIT;
    vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT | VK_PIPELINE_STAGE_HOST_BIT,
                         VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &b, 0, nullptr,
                         0, nullptr);
}

void CommandStream::barrier() {
    require_recording("barrier");
    VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    b.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    b.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                      VK_ACCESS_TRANSFER_WRITE_BIT;
    VkPipelineStageFlags stages = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
    vkCmdPipelineBarrier(cmd_, stages, stages, 0, 1, &b, 0, nullptr, 0, nullptr);
}

void CommandStream::copy(const Buffer& src, const Buffer& dst, uint64_t bytes, uint64_t src_offset,
                         uint64_t dst_offset) {
    require_recording("copy");
    if (src_offset + bytes > src.size() || dst_offset + bytes > dst.size())
        throw std::invalid_argument("copy of " + std::to_string(bytes) + " bytes from '" + src.label() + "' to '" +
                                    dst.label() + "' is out of range");
    if (bytes == 0) return;
    VkBufferCopy region{src_offset, dst_offset, bytes};
    vkCmdCopyBuffer(cmd_, src.handle(), dst.handle(), 1, &region);
}

void CommandStream::fill(const Buffer& dst, uint32_t value, uint64_t offset, uint64_t bytes) {
    require_recording("fill");
    if (offset % 4 != 0 || (bytes != VK_WHOLE_SIZE && (bytes % 4 != 0 || offset + bytes > dst.size())))
        throw std::invalid_argument("fill of '" + dst.label() + "' must be 4-byte aligned and in range");
    vkCmdFillBuffer(cmd_, dst.handle(), offset, bytes, value);
}

void CommandStream::begin_stage(const std::string& name) {
    require_recording("begin_stage");
    if (stage_open_) end_stage();
    stage_ = name;
    if (!queries_ || profile_dispatches_) return;
    write_start(name);
    stage_open_ = true;
}

void CommandStream::end_stage() {
    require_recording("end_stage");
    stage_.clear();
    if (!queries_ || !stage_open_) return;
    write_end();
    stage_open_ = false;
}

void CommandStream::write_start(const std::string& name) {
    if (stage_names_.size() == limits_.max_stages)
        throw std::invalid_argument("more than " + std::to_string(limits_.max_stages) + " timed stages per submission");
    vkCmdWriteTimestamp(cmd_, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, queries_,
                        2 * static_cast<uint32_t>(stage_names_.size()));
    stage_names_.push_back(name);
}

void CommandStream::write_end() {
    vkCmdWriteTimestamp(cmd_, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queries_,
                        2 * static_cast<uint32_t>(stage_names_.size() - 1) + 1);
}

void CommandStream::submit() {
    require_recording("submit");
    if (stage_open_) end_stage();
    VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    b.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    b.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                         VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &b, 0, nullptr, 0, nullptr);
    recording_ = false;
    VKF_CHECK(vkEndCommandBuffer(cmd_));
    VKF_CHECK(vkResetFences(context_->device(), 1, &fence_));
    VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
    submit.commandBufferCount = 1;
    submit.pCommandBuffers = &cmd_;
    VKF_CHECK(vkQueueSubmit(context_->compute_queue(), 1, &submit, fence_));
    in_flight_ = true;
}

void CommandStream::wait(uint64_t timeout_ns) {
    if (!in_flight_) return;
    context_->wait_fence(fence_, timeout_ns ? timeout_ns : kDefaultTimeoutNs);
    in_flight_ = false;
    read_timestamps();
}

void CommandStream::read_timestamps() {
    stage_ms_.clear();
    if (!queries_ || stage_names_.empty()) return;
    std::vector<uint64_t> ticks(2 * stage_names_.size());
    VKF_CHECK(vkGetQueryPoolResults(context_->device(), queries_, 0, static_cast<uint32_t>(ticks.size()),
                                    ticks.size() * sizeof(uint64_t), ticks.data(), sizeof(uint64_t),
                                    VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT));
    double period_ms = context_->selected().timestamp_period_ns * 1e-6;
    for (size_t i = 0; i < stage_names_.size(); ++i)
        stage_ms_[stage_names_[i]] += double(ticks[2 * i + 1] - ticks[2 * i]) * period_ms;
}

}  // namespace vkf
