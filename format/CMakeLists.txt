# btfz_format: the .btfz reader/writer, validator and CPU evaluator (C and C++ API). No Vulkan.
file(GLOB BTFZ_FORMAT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(btfz_format STATIC ${BTFZ_FORMAT_SOURCES})
target_include_directories(btfz_format PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(btfz_format PRIVATE ${BTFZ_ZSTD})
target_compile_definitions(btfz_format PUBLIC BTFZ_VERSION_STRING="${PROJECT_VERSION}")
