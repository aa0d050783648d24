// The vkfusion._native extension: conversion and forwarding only; all logic lives in the engine
// and stage classes. One register_*.cpp per area.
#include <pybind11/pybind11.h>

#include "register.hpp"

PYBIND11_MODULE(_native, m) {
    m.doc() = "vkfusion native engine (Vulkan compute)";
    vkf::bindings::register_engine(m);
    vkf::bindings::register_stages(m);
}
