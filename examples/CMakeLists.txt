# Examples for engine programmers; built with the project and run as tests.
add_executable(btfz_example_evaluate evaluate.c)
target_link_libraries(btfz_example_evaluate PRIVATE btfz_format m)
set_target_properties(btfz_example_evaluate PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON LINKER_LANGUAGE CXX)
if(BTFZ_TESTS)
  add_test(NAME "examples: evaluate a conformance file through the C API"
           COMMAND btfz_example_evaluate ${PROJECT_SOURCE_DIR}/spec/conformance/files/valid_tiled_zstd.btfz
                   ${CMAKE_CURRENT_BINARY_DIR}/evaluate.pfm 40 30 10 200)
  set_tests_properties("examples: evaluate a conformance file through the C API" PROPERTIES
                       PASS_REGULAR_EXPRESSION "linear RGB at light")
  if(EXISTS ${PROJECT_SOURCE_DIR}/spec/conformance/files/valid_joint.btfz)
    add_test(NAME "examples: evaluate a joint angular conformance file through the C API"
             COMMAND btfz_example_evaluate ${PROJECT_SOURCE_DIR}/spec/conformance/files/valid_joint.btfz
                     ${CMAKE_CURRENT_BINARY_DIR}/evaluate_joint.pfm 40 30 10 200)
    set_tests_properties("examples: evaluate a joint angular conformance file through the C API" PROPERTIES
                         PASS_REGULAR_EXPRESSION "joint angular, rank [1-9][0-9]*.*linear RGB at light")
  endif()
endif()

# vulkan_decode: the C API + btfz_decode.glsl in a minimal Vulkan compute program (C99), run on the
# first Vulkan device (lavapipe on CI) and compared with the CPU evaluator.
if(BTFZ_VULKAN)
  set(_spv ${CMAKE_CURRENT_BINARY_DIR}/vulkan_decode.spv)
  add_custom_command(OUTPUT ${_spv}
                     COMMAND ${GLSLANG_VALIDATOR} --quiet -V --target-env vulkan1.2 -I${PROJECT_SOURCE_DIR}/shaders
                             -I${PROJECT_SOURCE_DIR}/format/include/btfz -o ${_spv} ${CMAKE_CURRENT_SOURCE_DIR}/vulkan_decode/decode.comp
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vulkan_decode/decode.comp ${PROJECT_SOURCE_DIR}/shaders/btfz_decode.glsl
                             ${PROJECT_SOURCE_DIR}/format/include/btfz/btfz_gpu_layout.h
                     COMMENT "SPIR-V examples/vulkan_decode/decode.comp" VERBATIM)
  add_custom_target(btfz_example_vulkan_decode_spv ALL DEPENDS ${_spv})
  add_executable(btfz_example_vulkan_decode vulkan_decode/main.c)
  target_link_libraries(btfz_example_vulkan_decode PRIVATE btfz_format Vulkan::Vulkan m)
  set_target_properties(btfz_example_vulkan_decode PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  add_dependencies(btfz_example_vulkan_decode btfz_example_vulkan_decode_spv)
  if(BTFZ_TESTS)
    set(_files valid_tiled_zstd valid_rgb_unnormalised valid_sparse_edge_tiles)
    # Joint angular dictionaries (spec 6.9): the suite's joint cases, where this tree has them.
    foreach(_j valid_joint valid_joint_layered valid_joint_external)
      if(EXISTS ${PROJECT_SOURCE_DIR}/spec/conformance/files/${_j}.btfz)
        list(APPEND _files ${_j})
      endif()
    endforeach()
    foreach(_f ${_files})
      add_test(NAME "examples: vulkan_decode ${_f} on the GPU equals the CPU evaluator"
               COMMAND btfz_example_vulkan_decode ${PROJECT_SOURCE_DIR}/spec/conformance/files/${_f}.btfz ${_spv})
      # 3: no Vulkan device (or driver failure) is not this example's fault; skip.
      set_tests_properties("examples: vulkan_decode ${_f} on the GPU equals the CPU evaluator" PROPERTIES SKIP_RETURN_CODE 3)
    endforeach()
  endif()
endif()
