# btfz_format: the .btfz reader/writer, validator and CPU evaluator (C and C++ API). No Vulkan.
file(GLOB BTFZ_FORMAT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(btfz_format STATIC ${BTFZ_FORMAT_SOURCES})
target_include_directories(btfz_format PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(btfz_format PRIVATE ${BTFZ_ZSTD})
target_compile_definitions(btfz_format PUBLIC BTFZ_VERSION_STRING="${PROJECT_VERSION}")

# libFuzzer target for the reader (scripts/fuzz.sh runs it). The library sources are compiled into
# it again with coverage instrumentation, so the fuzzer sees inside the decoder.
if(BTFZ_FUZZ)
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    add_executable(btfz_fuzz_reader ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz_reader.cpp ${BTFZ_FORMAT_SOURCES})
    target_include_directories(btfz_fuzz_reader PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_compile_definitions(btfz_fuzz_reader PRIVATE BTFZ_VERSION_STRING="${PROJECT_VERSION}" BTFZ_FUZZING_IGNORE_CHECKSUMS=1)
    target_compile_options(btfz_fuzz_reader PRIVATE -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
    target_link_options(btfz_fuzz_reader PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_libraries(btfz_fuzz_reader PRIVATE ${BTFZ_ZSTD})
  else()
    message(WARNING "BTFZ_FUZZ needs clang (CXX=clang++); the fuzz target is not built with ${CMAKE_CXX_COMPILER_ID}")
  endif()
endif()

# btfz.h must stay valid C.
add_library(btfz_c_header_check OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/c_check/btfz_h_is_c.c)
target_include_directories(btfz_c_header_check PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
set_target_properties(btfz_c_header_check PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
