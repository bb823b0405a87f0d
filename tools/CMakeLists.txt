# The btfz command-line program: one binary, one source file per subcommand group.
file(GLOB BTFZ_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(btfz ${BTFZ_TOOL_SOURCES})
target_link_libraries(btfz PRIVATE btfz_pipeline btfz_engine btfz_io btfz_format)
# compare --heatmap ERR.png writes through libpng (libpng-dev).
find_package(PNG REQUIRED)
target_link_libraries(btfz PRIVATE PNG::PNG)
