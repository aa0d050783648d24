#include "validation_log.hpp"

#include <mutex>

namespace vkf {
namespace {
std::mutex& log_mutex() {
    static std::mutex m;
    return m;
}
std::vector<std::string>& log_store() {
    static std::vector<std::string> store;
    return store;
}
}  // namespace

void record_validation_message(const std::string& message) {
    std::lock_guard<std::mutex> lock(log_mutex());
    log_store().push_back(message);
}

std::vector<std::string> validation_messages() {
    std::lock_guard<std::mutex> lock(log_mutex());
    return log_store();
}

void clear_validation_messages() {
    std::lock_guard<std::mutex> lock(log_mutex());
    log_store().clear();
}

}  // namespace vkf
