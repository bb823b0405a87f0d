# btfz_pipeline: the compress, train and compare pipelines as a library (pipeline/pipeline.hpp).
# The btfz tool, the Python module and the MPI drivers are front ends over it.
file(GLOB BTFZ_PIPELINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(btfz_pipeline STATIC ${BTFZ_PIPELINE_SOURCES})
target_include_directories(btfz_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(btfz_pipeline PUBLIC btfz_engine btfz_io btfz_format)
set_target_properties(btfz_pipeline PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(btfz::pipeline ALIAS btfz_pipeline)

# MPI (issue 12, pipeline/distributed.hpp): optional, on when CMake's FindMPI finds an MPI for C++
# (Debian: libopenmpi-dev openmpi-bin). Off: the same library runs every job as one process.
find_package(MPI COMPONENTS CXX QUIET)
option(BTFZ_MPI "Build the MPI split of train and compress-many (needs MPI, e.g. Open MPI)" ${MPI_CXX_FOUND})
if(BTFZ_MPI)
  if(NOT MPI_CXX_FOUND)
    message(FATAL_ERROR "BTFZ_MPI is ON but no MPI for C++ was found (Debian: libopenmpi-dev openmpi-bin); "
                        "configure with -DBTFZ_MPI=OFF to build without it")
  endif()
  target_link_libraries(btfz_pipeline PUBLIC MPI::MPI_CXX)
  target_compile_definitions(btfz_pipeline PUBLIC BTFZ_HAVE_MPI=1)
  message(STATUS "btfz MPI: ${MPI_CXX_LIBRARY_VERSION_STRING}")
endif()
