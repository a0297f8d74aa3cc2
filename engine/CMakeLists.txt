# engine: select, match, align, render, blend, cracks, density, the pipeline.
# Only this layer sees Ceres and OpenCV's feature code.
soffit_library(soffit_engine
  PUBLIC_DEPS soffit_tiles
  PRIVATE_DEPS Ceres::ceres ${OpenCV_LIBS} TBB::tbb OpenImageIO::OpenImageIO)
