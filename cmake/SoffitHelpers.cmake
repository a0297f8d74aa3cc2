# Build helpers shared by every folder.

# -Wno-restrict: GCC 12 reports false positives inside std::string concatenation (GCC PR 105329).
set(SOFFIT_WARNINGS -Wall -Wextra -Wpedantic -Wno-unused-parameter -Wno-restrict)

if(SOFFIT_CLANG_TIDY)
  find_program(SOFFIT_CLANG_TIDY_EXE NAMES clang-tidy clang-tidy-14 REQUIRED)
endif()

# soffit_library(NAME folder DEPS ... [EXCLUDE_DIRS sub ...]): one static library made of every
# .cpp in the folder (recursively, but for the subfolders EXCLUDE_DIRS names). Sources are globbed so that adding a file to a layer needs no CMake edit;
# CONFIGURE_DEPENDS makes the build notice new files.
function(soffit_library name)
  cmake_parse_arguments(ARG "" "" "PUBLIC_DEPS;PRIVATE_DEPS;EXCLUDE_DIRS" ${ARGN})
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  # Programs' entry points (tools/main.cpp, tools/blend_main.cpp, tools/launcher.cpp) are not
  # library code.
  list(FILTER srcs EXCLUDE REGEX "/(main|[a-z]+_main|launcher)\\.cpp$")
  # Subfolders built as something else (io/codecs: a module of its own).
  foreach(dir ${ARG_EXCLUDE_DIRS})
    list(FILTER srcs EXCLUDE REGEX "^${CMAKE_CURRENT_SOURCE_DIR}/${dir}/")
  endforeach()
  add_library(${name} STATIC ${srcs} ${PROJECT_SOURCE_DIR}/cmake/layer_anchor.cpp)
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_options(${name} PRIVATE ${SOFFIT_WARNINGS})
  target_link_libraries(${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  if(SOFFIT_CLANG_TIDY)
    set_target_properties(${name} PROPERTIES CXX_CLANG_TIDY "${SOFFIT_CLANG_TIDY_EXE}")
  endif()
endfunction()

# soffit_test(FILE): one GoogleTest executable per test file; the ctest name mirrors the path
# under tests/ (tests/tiles/tile_cache_test.cpp -> tiles/tile_cache_test).
function(soffit_test file)
  file(RELATIVE_PATH rel ${PROJECT_SOURCE_DIR}/tests ${file})
  string(REGEX REPLACE "\\.cpp$" "" test_name ${rel})
  string(REPLACE "/" "_" target ${test_name})
  add_executable(${target} ${file})
  target_compile_options(${target} PRIVATE ${SOFFIT_WARNINGS})
  # OpenImageIO too: tests read outputs back with it directly (the code under test reaches it
  # only through the codec module, io/codecs.h).
  target_link_libraries(${target} PRIVATE soffit_tools GTest::gtest GTest::gtest_main GTest::gmock
                                          OpenImageIO::OpenImageIO)
  add_dependencies(${target} soffit_codecs)
  target_compile_definitions(${target} PRIVATE
    SOFFIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SOFFIT_BINARY_DIR="${PROJECT_BINARY_DIR}"
    SOFFIT_CLI="$<TARGET_FILE:soffit>")
  add_dependencies(${target} soffit)
  add_test(NAME ${test_name} COMMAND ${target})
  set_tests_properties(${test_name} PROPERTIES WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
endfunction()
