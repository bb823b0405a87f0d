# A parent project that takes btfz with add_subdirectory (FetchContent does the same): it must get
# the decoder library alone, and btfz must leave the parent's cache as it found it.
cmake_minimum_required(VERSION 3.20)
project(btfz_parent LANGUAGES C CXX)

get_cmake_property(_before CACHE_VARIABLES)
foreach(_v IN LISTS _before)
  get_property(_was_${_v} CACHE ${_v} PROPERTY VALUE)
endforeach()

add_subdirectory(${BTFZ_SOURCE} btfz)

get_cmake_property(_after CACHE_VARIABLES)
foreach(_v IN LISTS _before)
  get_property(_now CACHE ${_v} PROPERTY VALUE)
  if(NOT "${_now}" STREQUAL "${_was_${_v}}")
    message(FATAL_ERROR "btfz changed the parent's cache variable ${_v}: '${_was_${_v}}' -> '${_now}'")
  endif()
endforeach()
foreach(_v IN LISTS _after)
  # Only btfz's own options and the cached results of its find_package(zstd) / (Threads) checks,
  # which a parent's own find_package would create the same way.
  if(NOT _v IN_LIST _before AND NOT _v MATCHES "^(BTFZ_|btfz_|zstd_DIR$|CMAKE_HAVE_LIBC_PTHREAD$|CMAKE_HAVE_PTHREADS?_CREATE$|CMAKE_HAVE_PTHREAD_H$|FIND_PACKAGE_MESSAGE_DETAILS_Threads$)")
    message(FATAL_ERROR "btfz added the cache variable ${_v} to the parent")
  endif()
endforeach()
foreach(_t btfz_engine btfz_io btfz btfz_example_evaluate btfz_conformance test_format btfz_format_shared)
  if(TARGET ${_t})
    message(FATAL_ERROR "a subproject btfz defines ${_t}: expected the decoder library alone")
  endif()
endforeach()
if(NOT TARGET btfz::format)
  message(FATAL_ERROR "btfz::format is missing")
endif()

add_executable(parent_c ${BTFZ_SOURCE}/tests/package/consumer/consumer.c)
target_link_libraries(parent_c PRIVATE btfz::format)
set_target_properties(parent_c PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
