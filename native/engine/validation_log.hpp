// Process-wide store of messages from the Vulkan debug messenger (validation layer).
#pragma once

#include <string>
#include <vector>

namespace vkf {

// Messages are appended by the debug callback from any thread and read by tests.
void record_validation_message(const std::string& message);
std::vector<std::string> validation_messages();
void clear_validation_messages();

}  // namespace vkf
