# The package as users take it: install this build into a scratch prefix, then build and run
# consumer projects against it with find_package(btfz) and with pkg-config; compile the GLSL include
# for Vulkan, OpenGL and GLSL ES 3.10, and the README's GLSL snippet exactly as printed.
if(NOT GLSLANG_VALIDATOR)
  find_program(GLSLANG_VALIDATOR glslangValidator)
endif()
set(_pkg ${CMAKE_CURRENT_BINARY_DIR})
set(_prefix ${_pkg}/prefix)
set(_file ${PROJECT_SOURCE_DIR}/spec/conformance/files/valid_tiled_zstd.btfz)
set(_common -DBUILD_DIR=${PROJECT_BINARY_DIR} -DPREFIX=${_prefix} -DWORK=${_pkg}/work -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
            -DHERE=${CMAKE_CURRENT_SOURCE_DIR} -DVERSION=${PROJECT_VERSION} -DFILE=${_file}
            -DC_COMPILER=${CMAKE_C_COMPILER} -DCXX_COMPILER=${CMAKE_CXX_COMPILER} -DGENERATOR=${CMAKE_GENERATOR}
            -DGLSLANG=${GLSLANG_VALIDATOR} -DENGINE=${BTFZ_VULKAN} -DLIBDIR=${CMAKE_INSTALL_LIBDIR})

if(BTFZ_INSTALL)
  add_test(NAME "package: cmake --install into a prefix" COMMAND ${CMAKE_COMMAND} ${_common} -DMODE=install -P ${CMAKE_CURRENT_SOURCE_DIR}/run.cmake)
  set_tests_properties("package: cmake --install into a prefix" PROPERTIES FIXTURES_SETUP btfz_prefix)
  add_test(NAME "package: find_package(btfz) consumers (C99 static and shared, C++)"
           COMMAND ${CMAKE_COMMAND} ${_common} -DMODE=find_package -P ${CMAKE_CURRENT_SOURCE_DIR}/run.cmake)
  find_program(BTFZ_PKG_CONFIG pkg-config)
  if(BTFZ_PKG_CONFIG)
    add_test(NAME "package: pkg-config consumer (C99, shared)"
             COMMAND ${CMAKE_COMMAND} ${_common} -DPKG_CONFIG=${BTFZ_PKG_CONFIG} -DMODE=pkg_config -P ${CMAKE_CURRENT_SOURCE_DIR}/run.cmake)
    set_tests_properties("package: pkg-config consumer (C99, shared)" PROPERTIES FIXTURES_REQUIRED btfz_prefix)
  endif()
  set_tests_properties("package: find_package(btfz) consumers (C99 static and shared, C++)" PROPERTIES
                       FIXTURES_REQUIRED btfz_prefix SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()

# add_subdirectory / FetchContent: decoder only, the parent's cache untouched (builds the format
# library once more, about a minute on 2 cores).
add_test(NAME "package: add_subdirectory gives the decoder alone and leaves the parent's cache"
         COMMAND ${CMAKE_COMMAND} ${_common} -DMODE=subproject -P ${CMAKE_CURRENT_SOURCE_DIR}/run.cmake)
set_tests_properties("package: add_subdirectory gives the decoder alone and leaves the parent's cache" PROPERTIES TIMEOUT 600)

if(GLSLANG_VALIDATOR)
  add_test(NAME "package: btfz_decode.glsl compiles for Vulkan, OpenGL 4.50 and GLSL ES 3.10"
           COMMAND ${CMAKE_COMMAND} ${_common} -DMODE=glsl -P ${CMAKE_CURRENT_SOURCE_DIR}/run.cmake)
  add_test(NAME "package: the README GLSL snippet compiles as written"
           COMMAND ${CMAKE_COMMAND} ${_common} -DMODE=readme -P ${CMAKE_CURRENT_SOURCE_DIR}/run.cmake)
endif()

# `btfz bench decode --json`: keys and work per evaluation, on a small shape (seconds).
if(TARGET btfz)
  add_test(NAME "bench: btfz bench decode --json reports rates, work per evaluation and ratios"
           COMMAND ${CMAKE_COMMAND} -DBTFZ=$<TARGET_FILE:btfz> -P ${CMAKE_CURRENT_SOURCE_DIR}/bench_json.cmake)
  set_tests_properties("bench: btfz bench decode --json reports rates, work per evaluation and ratios" PROPERTIES TIMEOUT 120)
endif()
