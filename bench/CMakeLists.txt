# Benchmarks and peer comparisons: built with the project, never run by ctest.
add_executable(soffit_bench_texture pyramid/make_texture.cpp)
target_compile_options(soffit_bench_texture PRIVATE ${SOFFIT_WARNINGS})
target_link_libraries(soffit_bench_texture PRIVATE soffit_tools TIFF::TIFF TBB::tbb)

add_executable(soffit_bench_synth_layers blend/synth_layers.cpp)
target_compile_options(soffit_bench_synth_layers PRIVATE ${SOFFIT_WARNINGS})
target_link_libraries(soffit_bench_synth_layers PRIVATE soffit_tools TIFF::TIFF TBB::tbb)
