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
