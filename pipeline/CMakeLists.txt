# btfz_pipeline: the compress, train and compare pipelines as a library (pipeline/pipeline.hpp).
# The btfz tool, the Python module and the MPI drivers are front ends over it.
file(GLOB BTFZ_PIPELINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(btfz_pipeline STATIC ${BTFZ_PIPELINE_SOURCES})
target_include_directories(btfz_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(btfz_pipeline PUBLIC btfz_engine btfz_io btfz_format)
set_target_properties(btfz_pipeline PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(btfz::pipeline ALIAS btfz_pipeline)
