# tiles: tile keys, the disk-backed tile store, the bounded tile cache, canvas views, pyramids.
# zstd is the tile store's optional spill compression (Debian's libzstd-dev ships a CMake config).
find_package(zstd REQUIRED CONFIG)
soffit_library(soffit_tiles
  PUBLIC_DEPS soffit_io
  PRIVATE_DEPS TBB::tbb zstd::libzstd_shared)
