# engine: select, match, align, render, blend, cracks, density, the pipeline.
# Only this layer sees Ceres and OpenCV's feature code. OpenCV's imgcodecs (cv::imread) is in
# the codec module (io/codecs.h), like OpenImageIO. OpenCV core is public: cv::Mat is in
# engine/match/survey_image_cache.h.
soffit_library(soffit_engine
  PUBLIC_DEPS soffit_tiles opencv_core
  PRIVATE_DEPS Ceres::ceres opencv_imgproc opencv_features2d opencv_calib3d
               opencv_ml TBB::tbb)
