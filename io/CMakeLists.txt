# btfz_io: BTF sources (synthetic, Bonn .btf, EXR folders, .btfz), pre-processing, EXR export,
# import of the reference implementation's release files.
file(GLOB BTFZ_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(btfz_io STATIC ${BTFZ_IO_SOURCES})
target_include_directories(btfz_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(btfz_io PUBLIC btfz_format PRIVATE OpenEXR::OpenEXR)
# The Bonn DFMF reader reconstructs blocks through cblas_sgemm (OpenBLAS, as the engine's native backend).
find_package(OpenBLAS CONFIG REQUIRED)
target_include_directories(btfz_io PRIVATE ${OpenBLAS_INCLUDE_DIRS})
target_link_libraries(btfz_io PRIVATE ${OpenBLAS_LIBRARIES})

# Default ensembles (data/ensembles/, default_ensemble.hpp): found in the source tree when run from
# the build, and in share/btfz once installed.
include(GNUInstallDirs)
target_compile_definitions(btfz_io PRIVATE BTFZ_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
                           BTFZ_INSTALL_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/btfz")
install(DIRECTORY ${PROJECT_SOURCE_DIR}/data/ensembles DESTINATION ${CMAKE_INSTALL_DATADIR}/btfz OPTIONAL)
