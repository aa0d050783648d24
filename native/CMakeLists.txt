file(GLOB VKF_ENGINE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/engine/*.cpp"
     "${CMAKE_CURRENT_SOURCE_DIR}/stages/*.cpp")
file(GLOB VKF_BINDING_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp")

# The engine and stages: plain C++ on Vulkan, no Python.
add_library(vkf_engine STATIC ${VKF_ENGINE_SOURCES} $<TARGET_OBJECTS:vkf_shaders>)
target_include_directories(vkf_engine PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/engine" "${CMAKE_CURRENT_SOURCE_DIR}/stages")
target_link_libraries(vkf_engine PUBLIC Vulkan::Vulkan)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(vkf_engine PRIVATE -Wall -Wextra -Wno-missing-field-initializers)
endif()

pybind11_add_module(_native ${VKF_BINDING_SOURCES})
target_link_libraries(_native PRIVATE vkf_engine)
install(TARGETS _native LIBRARY DESTINATION vkfusion)
