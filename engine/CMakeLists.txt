# btfz_engine: Vulkan context, compute kernels (projection, selection, membership, decoding,
# training) and their plain C++ references.
file(GLOB BTFZ_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(btfz_engine STATIC ${BTFZ_ENGINE_SOURCES})
target_include_directories(btfz_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(btfz_engine PUBLIC btfz_format Vulkan::Vulkan Threads::Threads PRIVATE btfz_shaders)
# compare and the PCA baseline (issue 8) read sources through io/ (build tree only: btfz_io is not installed).
target_link_libraries(btfz_engine PUBLIC $<BUILD_INTERFACE:btfz_io>)

# The native CPU backend's mode products go through CBLAS (OpenBLAS from Debian: libopenblas-dev).
find_package(OpenBLAS CONFIG REQUIRED)
target_include_directories(btfz_engine PRIVATE ${OpenBLAS_INCLUDE_DIRS})
target_link_libraries(btfz_engine PRIVATE ${OpenBLAS_LIBRARIES})
# Dense eigen-decompositions and SVDs (the PCA baseline) use Eigen (libeigen3-dev), header-only.
find_package(Eigen3 3.3 CONFIG REQUIRED)
target_link_libraries(btfz_engine PRIVATE Eigen3::Eigen)
