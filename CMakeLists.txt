cmake_minimum_required(VERSION 3.22)
project(soffit VERSION 0.1.0 LANGUAGES C CXX)

# Release unless asked otherwise: the engine is useless at -O0 on gigapixel canvases.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# Link only the shared libraries a binary really uses: OpenCV and Ceres pull in hundreds, and
# loading them all costs every `soffit` invocation a fifth of a second.
add_link_options(-Wl,--as-needed)

option(SOFFIT_BUILD_TESTS "Build the GoogleTest suites" ON)
option(SOFFIT_CLANG_TIDY "Run clang-tidy on the project's sources while compiling" OFF)
option(SOFFIT_NATIVE "Compile for the build machine's CPU (-march=native); OFF: any x86-64" ON)

# Floating-point expressions are rounded as written, never fused into multiply-adds: the
# blender's single-owner path and its pyramids must give the very same bits from different
# code (docs/blending.md), and a contraction the compiler makes in one and not the other
# breaks that. GCC fuses by default in C++ whenever the target has FMA.
add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-ffp-contract=off>)
# soffit is built where it runs (tools/quickstart.sh), so by default its pixel loops use the
# machine's vector width: Debian's compiler otherwise targets the 2003 x86-64 baseline (SSE2),
# a quarter of what the AVX-512 machines it runs on can do. The blend's and the mosaic's pixels
# came out byte-identical with and without it; the alignment differs in the last bits of the
# sums Eigen vectorises (docs/building.md).
if(SOFFIT_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native SOFFIT_HAS_MARCH_NATIVE)
  if(SOFFIT_HAS_MARCH_NATIVE)
    add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-march=native>)
  endif()
endif()

include(cmake/SoffitHelpers.cmake)

# Every third-party dependency comes from a Debian 12 package with its own CMake config.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenImageIO REQUIRED CONFIG)
find_package(OpenEXR REQUIRED CONFIG)
find_package(Ceres REQUIRED CONFIG)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d ml)
find_package(TBB REQUIRED CONFIG)
find_package(TIFF REQUIRED)
find_package(nlohmann_json 3.9 REQUIRED CONFIG)
find_package(CLI11 REQUIRED CONFIG)
find_package(Threads REQUIRED)

# Layers, one library per folder, each linking only the layer below it:
#   io <- tiles <- engine <- tools
add_subdirectory(io)
add_subdirectory(tiles)
add_subdirectory(engine)
add_subdirectory(tools)
add_subdirectory(bench)

if(SOFFIT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED CONFIG)
  add_subdirectory(tests)
endif()
