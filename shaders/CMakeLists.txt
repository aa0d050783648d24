# Compiles every shaders/*.comp to SPIR-V in the build tree (include dependencies tracked through
# glslang's depfile), validates it with spirv-val when available and embeds the words in a
# generated C++ source for the extension.
file(GLOB VKF_SHADERS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.comp")
find_program(SPIRV_VAL spirv-val)

set(VKF_SPV_DIR "${CMAKE_CURRENT_BINARY_DIR}/spv")
file(MAKE_DIRECTORY "${VKF_SPV_DIR}")
set(VKF_SPV_FILES)
foreach(src IN LISTS VKF_SHADERS)
  get_filename_component(name "${src}" NAME_WE)
  set(spv "${VKF_SPV_DIR}/${name}.spv")
  set(validate_cmd)
  if(SPIRV_VAL)
    set(validate_cmd COMMAND "${SPIRV_VAL}" --target-env vulkan1.1 "${spv}")
  endif()
  add_custom_command(
    OUTPUT "${spv}"
    COMMAND Vulkan::glslangValidator --target-env vulkan1.1 -I${CMAKE_CURRENT_SOURCE_DIR}/include
            --depfile "${spv}.d" -o "${spv}" "${src}"
    ${validate_cmd}
    DEPENDS "${src}"
    DEPFILE "${spv}.d"
    COMMENT "glslang ${name}.comp"
    VERBATIM)
  list(APPEND VKF_SPV_FILES "${spv}")
endforeach()

set(VKF_EMBEDDED "${CMAKE_CURRENT_BINARY_DIR}/embedded_shaders.cpp")
add_custom_command(
  OUTPUT "${VKF_EMBEDDED}"
  COMMAND "${Python_EXECUTABLE}" "${PROJECT_SOURCE_DIR}/tools/embed_spirv.py" "${VKF_EMBEDDED}" ${VKF_SPV_FILES}
  DEPENDS ${VKF_SPV_FILES} "${PROJECT_SOURCE_DIR}/tools/embed_spirv.py"
  COMMENT "embedding SPIR-V"
  VERBATIM)
add_library(vkf_shaders OBJECT "${VKF_EMBEDDED}")
target_include_directories(vkf_shaders PRIVATE "${PROJECT_SOURCE_DIR}/native/engine")
