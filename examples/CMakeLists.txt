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
endif()
