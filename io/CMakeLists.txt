# io: survey manifest, image reading, output writers, reports. Third-party dependencies only.

# The pyramid writers compress tiles on many threads themselves (libtiff encodes only on the
# thread that writes the file), so they link the codecs directly. Debian's libtiff-dev
# depends on all four, so they are present wherever libtiff is.
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
find_package(zstd REQUIRED CONFIG)
find_path(LIBDEFLATE_INCLUDE_DIR libdeflate.h REQUIRED)
find_library(LIBDEFLATE_LIBRARY deflate REQUIRED)
if(NOT TARGET soffit_libdeflate)
  add_library(soffit_libdeflate UNKNOWN IMPORTED)
  set_target_properties(soffit_libdeflate PROPERTIES
    IMPORTED_LOCATION "${LIBDEFLATE_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${LIBDEFLATE_INCLUDE_DIR}")
endif()

soffit_library(soffit_io
  EXCLUDE_DIRS codecs
  PUBLIC_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE_DEPS TIFF::TIFF TBB::tbb JPEG::JPEG PNG::PNG zstd::libzstd_shared soffit_libdeflate
               ${CMAKE_DL_LIBS})

# The codec module (io/codecs.h): OpenImageIO and OpenCV's imgcodecs, loaded on first use.
# It sees io's headers only (-z defs: any call into io's compiled code fails the link), and is
# written beside the soffit executable, where a copied or installed soffit looks for it first.
add_library(soffit_codecs MODULE codecs/codec_module.cpp)
target_include_directories(soffit_codecs PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_options(soffit_codecs PRIVATE ${SOFFIT_WARNINGS})
target_link_libraries(soffit_codecs PRIVATE OpenImageIO::OpenImageIO opencv_core opencv_imgcodecs
                                            TBB::tbb)
target_link_options(soffit_codecs PRIVATE -Wl,-z,defs)
set_target_properties(soffit_codecs PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tools)
target_compile_definitions(soffit_io PRIVATE SOFFIT_CODECS_MODULE="$<TARGET_FILE:soffit_codecs>")
