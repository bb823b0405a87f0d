# Conformance suite: generated valid/invalid .btfz files with golden outputs (see README.md here).
add_executable(btfz_conformance main.cpp cases.cpp decoded.cpp)
target_link_libraries(btfz_conformance PRIVATE btfz_format ${BTFZ_ZSTD})

set(_c ${CMAKE_CURRENT_SOURCE_DIR})
add_test(NAME "conformance: goldens"
         COMMAND btfz_conformance check ${_c}/cases.txt ${_c}/files ${_c}/golden ${PROJECT_SOURCE_DIR}/spec/btfz-v1.md)
add_test(NAME "conformance: generate"
         COMMAND btfz_conformance generate ${_c}/cases.txt ${CMAKE_CURRENT_BINARY_DIR}/files)
add_test(NAME "conformance: files up to date"
         COMMAND btfz_conformance same ${_c}/cases.txt ${_c}/files ${CMAKE_CURRENT_BINARY_DIR}/files)
set_tests_properties("conformance: files up to date" PROPERTIES DEPENDS "conformance: generate")

# Decoded values: the committed vectors hold through the C API and through a decoder written from
# the spec alone (decoded.cpp); conformance-regenerate rewrites them.
add_test(NAME "conformance: decoded values"
         COMMAND btfz_conformance decoded-check ${_c}/files ${_c}/decoded)

# The btfz program itself (built when BTFZ_VULKAN is on): same outputs, exit codes 0/1/2/3.
if(TARGET btfz)
  add_test(NAME "conformance: btfz tool"
           COMMAND btfz_conformance tool $<TARGET_FILE:btfz> ${_c}/cases.txt ${_c}/files ${_c}/golden)
endif()

# The golden JSON outputs follow spec/schemas (needs Python 3 with jsonschema; skipped otherwise).
find_package(Python3 COMPONENTS Interpreter QUIET)
if(Python3_FOUND)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import jsonschema" RESULT_VARIABLE _no_jsonschema OUTPUT_QUIET ERROR_QUIET)
  if(_no_jsonschema EQUAL 0)
    add_test(NAME "conformance: JSON schemas" COMMAND ${Python3_EXECUTABLE} ${_c}/check_schemas.py)
  endif()
endif()

# Rewrites files/ and golden/ in the source tree from cases.txt; review the diff before committing.
add_custom_target(conformance-regenerate
                  COMMAND btfz_conformance generate ${_c}/cases.txt ${_c}/files ${_c}/golden
                  COMMAND btfz_conformance decoded-generate ${_c}/files ${_c}/decoded
                  DEPENDS btfz_conformance)
