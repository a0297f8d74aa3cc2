# tools: the `soffit` command line and the synthetic survey generator.
# zstd compresses the render's tile journal (tools/render/tile_journal.h).
find_package(zstd REQUIRED CONFIG)
soffit_library(soffit_tools
  PUBLIC_DEPS soffit_engine
  PRIVATE_DEPS CLI11::CLI11 TBB::tbb zstd::libzstd_shared)

add_executable(soffit main.cpp)
target_compile_options(soffit PRIVATE ${SOFFIT_WARNINGS})
target_compile_definitions(soffit PRIVATE SOFFIT_VERSION="${PROJECT_VERSION}")
target_link_libraries(soffit PRIVATE soffit_tools CLI11::CLI11)
add_dependencies(soffit soffit_codecs)

# The viewer copies OpenSeadragon from the npm package installed in the source tree.
target_compile_definitions(soffit_tools PRIVATE SOFFIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The shipped default crack model (docs/cracks.md) is found in the source tree when soffit
# runs from its build folder.
target_compile_definitions(soffit_tools PRIVATE SOFFIT_MODEL_DIR="${PROJECT_SOURCE_DIR}/models")
