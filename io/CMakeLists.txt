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
  PUBLIC_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE_DEPS OpenImageIO::OpenImageIO TIFF::TIFF OpenEXR::OpenEXR TBB::tbb
               JPEG::JPEG PNG::PNG zstd::libzstd_shared soffit_libdeflate)
