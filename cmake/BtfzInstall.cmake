# Install rules and package files (BTFZ_INSTALL): the headers with btfz_decode.glsl and the GPU
# layout header under include/btfz/, libbtfz_format static and shared, btfz_engine, the btfz
# program, btfzConfig.cmake + version file (targets btfz::format, btfz::format_shared,
# btfz::engine) and btfz.pc. Components: format (decoder library), engine, tool.
include(CMakePackageConfigHelpers)
set(BTFZ_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/btfz CACHE STRING "Where btfzConfig.cmake is installed, relative to the prefix")

install(DIRECTORY ${PROJECT_SOURCE_DIR}/format/include/btfz DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT format
        FILES_MATCHING PATTERN "*.h" PATTERN "*.hpp")
install(FILES ${PROJECT_SOURCE_DIR}/shaders/btfz_decode.glsl DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/btfz COMPONENT format)

set(_btfz_format_targets btfz_format)
if(TARGET btfz_format_shared)
  list(APPEND _btfz_format_targets btfz_format_shared)
endif()
install(TARGETS ${_btfz_format_targets} EXPORT btfzFormatTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT format
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT format NAMELINK_COMPONENT format
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT format)
install(EXPORT btfzFormatTargets NAMESPACE btfz:: DESTINATION ${BTFZ_INSTALL_CMAKEDIR} COMPONENT format)

if(BTFZ_VULKAN)
  # engine/ and shaders/ name their include folders as source/build paths; an installed target
  # must not, so those become build-only and the installed engine reads include/.
  foreach(_t btfz_engine btfz_shaders)
    get_target_property(_dirs ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    set(_wrapped)
    foreach(_d IN LISTS _dirs)
      if(_d MATCHES "^\\$<")
        list(APPEND _wrapped "${_d}")
      else()
        list(APPEND _wrapped "$<BUILD_INTERFACE:${_d}>")
      endif()
    endforeach()
    list(APPEND _wrapped "$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")
    set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_wrapped}")
  endforeach()
  # btfz_shaders is the engine's embedded SPIR-V (a static library the static engine needs).
  set_target_properties(btfz_engine PROPERTIES EXPORT_NAME engine)
  set_target_properties(btfz_shaders PROPERTIES EXPORT_NAME engine_shaders)
  install(TARGETS btfz_engine btfz_shaders EXPORT btfzEngineTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT engine)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/engine/include/btfz/engine DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/btfz
          COMPONENT engine FILES_MATCHING PATTERN "*.hpp")
  install(EXPORT btfzEngineTargets NAMESPACE btfz:: DESTINATION ${BTFZ_INSTALL_CMAKEDIR} COMPONENT engine)
  install(TARGETS btfz RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT tool)
endif()

configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/btfzConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/btfzConfig.cmake INSTALL_DESTINATION ${BTFZ_INSTALL_CMAKEDIR}
                              PATH_VARS CMAKE_INSTALL_INCLUDEDIR)
# 0.x releases may change the C++ API between minor versions; the C API only grows.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/btfzConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/btfzConfig.cmake ${PROJECT_BINARY_DIR}/btfzConfigVersion.cmake
        DESTINATION ${BTFZ_INSTALL_CMAKEDIR} COMPONENT format)

# btfz.pc finds its prefix from its own folder (${pcfiledir}), so the installed tree can move.
if(IS_ABSOLUTE "${CMAKE_INSTALL_LIBDIR}")
  set(BTFZ_PC_PREFIX "${CMAKE_INSTALL_PREFIX}")
  set(BTFZ_PC_LIBDIR "${CMAKE_INSTALL_LIBDIR}")
else()
  file(RELATIVE_PATH _up /btfz_root/${CMAKE_INSTALL_LIBDIR}/pkgconfig /btfz_root)
  string(REGEX REPLACE "/$" "" _up "${_up}")
  set(BTFZ_PC_PREFIX "\${pcfiledir}/${_up}")
  set(BTFZ_PC_LIBDIR "\${prefix}/${CMAKE_INSTALL_LIBDIR}")
endif()
if(IS_ABSOLUTE "${CMAKE_INSTALL_INCLUDEDIR}")
  set(BTFZ_PC_INCLUDEDIR "${CMAKE_INSTALL_INCLUDEDIR}")
else()
  set(BTFZ_PC_INCLUDEDIR "\${prefix}/${CMAKE_INSTALL_INCLUDEDIR}")
endif()
configure_file(${PROJECT_SOURCE_DIR}/cmake/btfz.pc.in ${PROJECT_BINARY_DIR}/btfz.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/btfz.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT format)
