// numpy conversions shared by the bindings.
#pragma once

#include <pybind11/numpy.h>

#include <utility>
#include <vector>

namespace vkf::bindings {

// A numpy array that owns `v` (no copy), shaped (size / width, width), or (size,) when width is 1.
template <typename T>
pybind11::array_t<T> rows(std::vector<T>&& v, pybind11::ssize_t width) {
    auto* owned = new std::vector<T>(std::move(v));
    pybind11::capsule free_when_done(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
    pybind11::ssize_t n = static_cast<pybind11::ssize_t>(owned->size()) / width;
    if (width == 1) return pybind11::array_t<T>({n}, owned->data(), free_when_done);
    return pybind11::array_t<T>({n, width}, owned->data(), free_when_done);
}

// The elements of a C-contiguous numpy array as a vector.
template <typename T>
std::vector<T> to_vector(const pybind11::array_t<T, pybind11::array::c_style | pybind11::array::forcecast>& a) {
    return std::vector<T>(a.data(), a.data() + a.size());
}

}  // namespace vkf::bindings
