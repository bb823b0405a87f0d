# All compute shaders of the engine, compiled to SPIR-V and embedded (target btfz_shaders).
file(GLOB BTFZ_SHADER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.comp)
# btfz_decode.glsl includes the word layout of format/ (btfz_gpu_layout.h, shared with C).
file(GLOB BTFZ_SHADER_HEADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.h ${CMAKE_CURRENT_SOURCE_DIR}/*.glsl)
list(APPEND BTFZ_SHADER_HEADERS ${PROJECT_SOURCE_DIR}/format/include/btfz/btfz_gpu_layout.h)
btfz_embed_shaders(TARGET btfz_shaders SOURCES ${BTFZ_SHADER_SOURCES}
                   INCLUDE_DIRS ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/format/include/btfz
                   DEPENDS ${BTFZ_SHADER_HEADERS})
target_include_directories(btfz_shaders PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
