# btfz_embed_shaders(TARGET name SOURCES a.comp b.comp ... INCLUDE_DIRS dir ...)
# Compiles each GLSL compute shader to SPIR-V (Vulkan 1.2) with glslangValidator at build time and
# embeds the words in a static library as `const uint32_t btfz_spv_<name>[]` plus its word count,
# so the engine needs no shader files at run time.
function(btfz_embed_shaders)
  cmake_parse_arguments(ARG "" "TARGET" "SOURCES;INCLUDE_DIRS;DEPENDS" ${ARGN})
  set(gen_dir ${CMAKE_CURRENT_BINARY_DIR}/spv)
  file(MAKE_DIRECTORY ${gen_dir})
  set(includes)
  foreach(dir ${ARG_INCLUDE_DIRS})
    list(APPEND includes -I${dir})
  endforeach()
  set(outputs)
  set(decls "")
  set(table "")
  foreach(src ${ARG_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    get_filename_component(abs ${src} ABSOLUTE)
    set(spv ${gen_dir}/${name}.spv)
    set(cpp ${gen_dir}/${name}.spv.cpp)
    add_custom_command(
      OUTPUT ${cpp}
      COMMAND ${GLSLANG_VALIDATOR} --quiet -V --target-env vulkan1.2 -S comp ${includes} -o ${spv} ${abs}
      COMMAND ${CMAKE_COMMAND} -DSPV=${spv} -DOUT=${cpp} -DNAME=${name} -P ${PROJECT_SOURCE_DIR}/cmake/SpirvToCpp.cmake
      DEPENDS ${abs} ${ARG_DEPENDS} ${PROJECT_SOURCE_DIR}/cmake/SpirvToCpp.cmake
      COMMENT "SPIR-V ${name}"
      VERBATIM)
    list(APPEND outputs ${cpp})
    string(APPEND decls "extern const uint32_t btfz_spv_${name}[];\nextern const size_t btfz_spv_${name}_words;\n")
    string(APPEND table "    {\"${name}\", btfz_spv_${name}, &btfz_spv_${name}_words},\n")
  endforeach()
  file(WRITE ${gen_dir}/btfz_spirv.h.in "#pragma once\n#include <cstddef>\n#include <cstdint>\n${decls}")
  configure_file(${gen_dir}/btfz_spirv.h.in ${gen_dir}/btfz_spirv.h COPYONLY)
  # Registry: btfz_spirv_find(name, &words) returns the embedded code of a shader or nullptr.
  file(WRITE ${gen_dir}/btfz_spirv_registry.cpp.in "#include <cstring>\n#include \"btfz_spirv.h\"\nnamespace {\nstruct Entry { const char* name; const uint32_t* code; const size_t* words; };\nconst Entry kShaders[] = {\n${table}};\n}\nconst uint32_t* btfz_spirv_find(const char* name, size_t* words) {\n  for (const Entry& e : kShaders) if (!std::strcmp(e.name, name)) { *words = *e.words; return e.code; }\n  return nullptr;\n}\n")
  configure_file(${gen_dir}/btfz_spirv_registry.cpp.in ${gen_dir}/btfz_spirv_registry.cpp COPYONLY)
  string(APPEND decls "const uint32_t* btfz_spirv_find(const char* name, size_t* words);\n")
  file(WRITE ${gen_dir}/btfz_spirv.h.in "#pragma once\n#include <cstddef>\n#include <cstdint>\n${decls}")
  configure_file(${gen_dir}/btfz_spirv.h.in ${gen_dir}/btfz_spirv.h COPYONLY)
  add_library(${ARG_TARGET} STATIC ${outputs} ${gen_dir}/btfz_spirv_registry.cpp)
  target_include_directories(${ARG_TARGET} PUBLIC ${gen_dir})
endfunction()
