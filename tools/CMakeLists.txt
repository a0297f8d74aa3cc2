# tools: the `soffit` command line and the synthetic survey generator.
# zstd compresses the render's tile journal (tools/render/tile_journal.h).
find_package(zstd REQUIRED CONFIG)
soffit_library(soffit_tools
  PUBLIC_DEPS soffit_engine
  PRIVATE_DEPS CLI11::CLI11 TBB::tbb zstd::libzstd_shared)

# The command line proper, and `soffit`, which sets malloc's tunables before the command line
# and its libraries are loaded and then runs it in the same process (tools/launcher.cpp):
# soffit-blend for `soffit blend`, soffit-cli for everything else.
add_executable(soffit_cli main.cpp)
set_target_properties(soffit_cli PROPERTIES OUTPUT_NAME soffit-cli)
target_compile_options(soffit_cli PRIVATE ${SOFFIT_WARNINGS})
target_compile_definitions(soffit_cli PRIVATE SOFFIT_VERSION="${PROJECT_VERSION}")
target_link_libraries(soffit_cli PRIVATE soffit_tools CLI11::CLI11)
add_dependencies(soffit_cli soffit_codecs)

# `soffit blend` alone (tools/blend_main.cpp): --as-needed keeps only the libraries its code
# calls, so OpenCV and Ceres, which the other commands link, are not loaded.
add_executable(soffit_blend blend_main.cpp)
set_target_properties(soffit_blend PROPERTIES OUTPUT_NAME soffit-blend)
target_compile_options(soffit_blend PRIVATE ${SOFFIT_WARNINGS})
target_compile_definitions(soffit_blend PRIVATE SOFFIT_VERSION="${PROJECT_VERSION}")
target_link_libraries(soffit_blend PRIVATE soffit_tools CLI11::CLI11)
target_link_options(soffit_blend PRIVATE -Wl,--as-needed)
add_dependencies(soffit_blend soffit_codecs)

add_executable(soffit launcher.cpp)
target_compile_options(soffit PRIVATE ${SOFFIT_WARNINGS})
# The C library only: no C++ runtime to load before the command line's own.
target_include_directories(soffit PRIVATE ${PROJECT_SOURCE_DIR})
target_link_options(soffit PRIVATE -Wl,--as-needed)
add_dependencies(soffit soffit_cli soffit_blend)

# The viewer copies OpenSeadragon from the npm package installed in the source tree.
target_compile_definitions(soffit_tools PRIVATE SOFFIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The shipped default crack model (docs/cracks.md) is found in the source tree when soffit
# runs from its build folder.
target_compile_definitions(soffit_tools PRIVATE SOFFIT_MODEL_DIR="${PROJECT_SOURCE_DIR}/models")
