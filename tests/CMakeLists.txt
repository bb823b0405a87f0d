# One Catch2 executable per area; every TEST_CASE becomes a ctest test.
find_package(Catch2 REQUIRED)
include(Catch)
set(BTFZ_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "The shared/ folder with published data (tests skip when absent)")

function(btfz_test_area name)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp)
  if(NOT srcs)
    return()
  endif()
  add_executable(test_${name} ${CMAKE_CURRENT_SOURCE_DIR}/catch_main.cpp ${srcs})
  target_link_libraries(test_${name} PRIVATE Catch2::Catch2 ${ARGN})
  target_include_directories(test_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(test_${name} PRIVATE BTFZ_SHARED_DIR="${BTFZ_SHARED_DIR}"
                             BTFZ_SOURCE_DIR="${PROJECT_SOURCE_DIR}" BTFZ_BINARY_DIR="${PROJECT_BINARY_DIR}")
  catch_discover_tests(test_${name} TEST_PREFIX "${name}: " PROPERTIES TIMEOUT 600)
endfunction()

btfz_test_area(format btfz_format ${BTFZ_ZSTD})
if(BTFZ_VULKAN)
  btfz_test_area(engine btfz_engine btfz_io)
  btfz_test_area(io btfz_io btfz_engine)
  btfz_test_area(train btfz_engine btfz_io)
  btfz_test_area(quality btfz_engine btfz_io)
  btfz_test_area(pipeline btfz_pipeline)
endif()
# MPI (issue 12): the engine's distribution hook over in-process ranks (always), and, where the
# build has MPI (BTFZ_MPI, pipeline/), `mpirun -np 1/2/3 btfz train` against the single-process
# result, resume under another N, a killed rank, compress-many, bench train. Without MPI those
# skip with a message (BTFZ_MPIEXEC empty).
if(BTFZ_VULKAN)
  btfz_test_area(mpi btfz_engine btfz_io btfz_format)
  if(BTFZ_MPI)
    target_compile_definitions(test_mpi PRIVATE BTFZ_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  else()
    target_compile_definitions(test_mpi PRIVATE BTFZ_MPIEXEC="")
  endif()
endif()
