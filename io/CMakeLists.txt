# btfz_io: BTF sources (synthetic, Bonn .btf, EXR folders, .btfz), pre-processing, EXR export,
# import of the reference implementation's release files.
file(GLOB BTFZ_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(btfz_io STATIC ${BTFZ_IO_SOURCES})
target_include_directories(btfz_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(btfz_io PUBLIC btfz_format PRIVATE OpenEXR::OpenEXR)
