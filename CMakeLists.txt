cmake_minimum_required(VERSION 3.20)

# The release version is written once, in btfz.h (BTFZ_VERSION, also reported by btfz_version()).
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/format/include/btfz/btfz.h _btfz_version REGEX "^#define BTFZ_VERSION \"")
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" _btfz_version "${_btfz_version}")

# Top level, or a subproject (add_subdirectory / FetchContent)? PROJECT_IS_TOP_LEVEL needs 3.21.
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(BTFZ_TOP_LEVEL ON)
  project(btfz VERSION ${_btfz_version} LANGUAGES C CXX)
else()
  # project(VERSION) in a subproject would write CMAKE_PROJECT_VERSION into the parent's cache
  # when the parent has no version; the version variables are set by hand instead.
  set(BTFZ_TOP_LEVEL OFF)
  project(btfz LANGUAGES C CXX)
  set(PROJECT_VERSION ${_btfz_version})
  string(REPLACE "." ";" _btfz_parts ${_btfz_version})
  list(GET _btfz_parts 0 PROJECT_VERSION_MAJOR)
  list(GET _btfz_parts 1 PROJECT_VERSION_MINOR)
  list(GET _btfz_parts 2 PROJECT_VERSION_PATCH)
  set(btfz_VERSION ${PROJECT_VERSION})
endif()

# Directory-scoped settings: in a subproject they stay inside btfz's directories.
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# Only the top level picks a build type; a subproject uses whatever its parent chose.
if(BTFZ_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# As a subproject btfz is the decoder library alone (format/, no Vulkan, no tests, no examples,
# no install rules) unless the parent turns these on.
option(BTFZ_VULKAN "Build the Vulkan engine, io and the btfz tool (format/ always builds)" ${BTFZ_TOP_LEVEL})
option(BTFZ_TESTS "Build the tests" ${BTFZ_TOP_LEVEL})
option(BTFZ_EXAMPLES "Build the examples (run as tests when BTFZ_TESTS is on)" ${BTFZ_TOP_LEVEL})
option(BTFZ_SHARED "Also build libbtfz_format as a shared library (the C API)" ${BTFZ_TOP_LEVEL})
option(BTFZ_INSTALL "Generate install rules, btfzConfig.cmake and btfz.pc" ${BTFZ_TOP_LEVEL})
option(BTFZ_FUZZ "Build the libFuzzer target for the reader (needs clang)" OFF)

if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  # Vulkan structs are zero-initialised from their sType alone, the idiom -Wextra flags.
  add_compile_options(-Wall -Wextra -Wno-unused-parameter -Wno-missing-field-initializers)
endif()

find_package(Threads REQUIRED)
find_package(zstd CONFIG QUIET)
if(NOT TARGET zstd::libzstd_shared AND NOT TARGET zstd::libzstd_static)
  find_library(BTFZ_ZSTD_LIBRARY zstd REQUIRED)
  add_library(btfz_zstd_imported INTERFACE IMPORTED)
  target_link_libraries(btfz_zstd_imported INTERFACE ${BTFZ_ZSTD_LIBRARY})
  set(BTFZ_ZSTD btfz_zstd_imported)
elseif(TARGET zstd::libzstd_shared)
  set(BTFZ_ZSTD zstd::libzstd_shared)
else()
  set(BTFZ_ZSTD zstd::libzstd_static)
endif()

if(BTFZ_INSTALL)
  include(GNUInstallDirs)
endif()
if(BTFZ_TESTS)
  enable_testing()  # before any folder that registers tests (examples/)
endif()
add_subdirectory(format)

if(BTFZ_VULKAN)
  find_package(Vulkan REQUIRED)
  find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)
  find_package(Threads REQUIRED)
  find_package(OpenEXR CONFIG REQUIRED)
  include(cmake/EmbedSpirv.cmake)
  add_subdirectory(shaders)
  add_subdirectory(engine)
  add_subdirectory(io)
  add_subdirectory(pipeline)
  add_subdirectory(tools)
  add_library(btfz::engine ALIAS btfz_engine)
endif()

# The Python module (python/, import btfz): on by default at the top level when Python 3 with its
# development files and pybind11 are found. Debian's /usr/bin/python3 is preferred (a pyenv
# python3 on PATH usually lacks numpy); set Python3_EXECUTABLE to choose another.
set(_btfz_python_default OFF)
if(BTFZ_TOP_LEVEL AND (NOT DEFINED BTFZ_PYTHON OR BTFZ_PYTHON))
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development QUIET)
  if(Python3_FOUND)
    find_package(pybind11 CONFIG QUIET)
  endif()
  if(Python3_FOUND AND pybind11_FOUND)
    set(_btfz_python_default ON)
  endif()
endif()
option(BTFZ_PYTHON "Build the Python module (needs pybind11 and Python 3 development files)" ${_btfz_python_default})
if(BTFZ_PYTHON)
  if(NOT Python3_FOUND OR NOT pybind11_FOUND)
    message(FATAL_ERROR "BTFZ_PYTHON is ON but Python 3 (Interpreter, Development) or pybind11 was not found "
                        "(Debian: python3-dev python3-pybind11); configure with -DBTFZ_PYTHON=OFF to build without it")
  endif()
  message(STATUS "btfz Python module: ${Python3_EXECUTABLE} (${Python3_VERSION}), pybind11 ${pybind11_VERSION}")
  add_subdirectory(python)
endif()

# After the Vulkan block: examples/vulkan_decode needs Vulkan and glslangValidator.
if(BTFZ_EXAMPLES)
  add_subdirectory(examples)
endif()

if(BTFZ_INSTALL)
  include(cmake/BtfzInstall.cmake)
endif()

if(BTFZ_TESTS)
  add_subdirectory(tests)
  add_subdirectory(spec/conformance)
  add_subdirectory(tests/package)
endif()
