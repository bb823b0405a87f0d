# The btfz command-line program: one binary, one source file per subcommand group.
# The `btfz bench ...` subcommands live in bench/src/ (benchmarks beside their scripts and results).
file(GLOB BTFZ_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
file(GLOB BTFZ_BENCH_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bench/src/*.cpp)
add_executable(btfz ${BTFZ_TOOL_SOURCES} ${BTFZ_BENCH_SOURCES})
target_include_directories(btfz PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(btfz PRIVATE btfz_pipeline btfz_engine btfz_io btfz_format)
# compare --heatmap ERR.png writes through libpng (libpng-dev).
find_package(PNG REQUIRED)
target_link_libraries(btfz PRIVATE PNG::PNG)
