# btfz_format: the .btfz reader/writer, validator and CPU evaluator (C and C++ API). No Vulkan.
# btfz_format is static (C and C++ API); btfz_format_shared is the same code as libbtfz_format.so
# (BTFZ_SHARED), which exports the C API of btfz.h only, so its ABI is that of the C API.
file(GLOB BTFZ_FORMAT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)

if(CMAKE_INSTALL_INCLUDEDIR)
  set(_btfz_includedir ${CMAKE_INSTALL_INCLUDEDIR})
else()
  set(_btfz_includedir include)
endif()

function(btfz_format_library name type)
  add_library(${name} ${type} ${BTFZ_FORMAT_SOURCES})
  target_include_directories(${name} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                             $<INSTALL_INTERFACE:${_btfz_includedir}>)
  # zstd: the target found here inside the build, btfz::zstd (made by btfzConfig.cmake) once installed.
  target_link_libraries(${name} PRIVATE $<BUILD_INTERFACE:${BTFZ_ZSTD}>)
  # The C API's batch evaluation runs on std::thread.
  target_link_libraries(${name} PRIVATE Threads::Threads)
  # BTFZ_VERSION_STRING is for btfz's own programs (tools, io); users call btfz_version().
  target_compile_definitions(${name} PUBLIC $<BUILD_INTERFACE:BTFZ_VERSION_STRING="${PROJECT_VERSION}">)
  target_compile_features(${name} PUBLIC cxx_std_17)
endfunction()

btfz_format_library(btfz_format STATIC)
set_target_properties(btfz_format PROPERTIES EXPORT_NAME format)
# A static library's private dependencies reach its users: zstd through btfz::zstd.
target_link_libraries(btfz_format INTERFACE $<INSTALL_INTERFACE:btfz::zstd>)
add_library(btfz::format ALIAS btfz_format)

if(BTFZ_SHARED)
  btfz_format_library(btfz_format_shared SHARED)
  # Only BTFZ_API symbols leave the library; BTFZ_BUILD_SHARED gives them dllexport on Windows,
  # BTFZ_USE_SHARED dllimport for users. The library itself carries libstdc++ as a dependency,
  # so C programs link it with no extra flags.
  set_target_properties(btfz_format_shared PROPERTIES
                        OUTPUT_NAME btfz_format EXPORT_NAME format_shared
                        VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
                        CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  target_compile_definitions(btfz_format_shared PRIVATE BTFZ_BUILD_SHARED INTERFACE BTFZ_USE_SHARED)
  add_library(btfz::format_shared ALIAS btfz_format_shared)
endif()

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

# btfz.h (and the GPU layout header it shares with GLSL) must stay valid C.
if(BTFZ_TESTS)
  add_library(btfz_c_header_check OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/c_check/btfz_h_is_c.c)
  target_include_directories(btfz_c_header_check PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
  set_target_properties(btfz_c_header_check PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
endif()
