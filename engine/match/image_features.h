// What the matcher keeps of one image between pairs: the SIFT keypoints and descriptors of the
// coarsest pyramid level and the Shi-Tomasi corners of every level.
//
// These are per image, not per pair, so each image is analysed once however many pairs it is
// in, and the result can be written to the feature store (feature_file.h) and dropped from
// memory. Coordinates are in the pixels of the level they were found on (see ImagePyramid
// for the mapping to full resolution).
// Memory: about 150 bytes per SIFT keypoint and 8 per corner; a few hundred KiB per image at
// the defaults. Thread safety: a plain value.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace soffit {

struct SiftKeypoint {
  float x = 0;  // coarsest-level pixels
  float y = 0;
  float size = 0;
  float angle = 0;  // degrees, as OpenCV reports it
  float response = 0;
  int32_t octave = 0;  // OpenCV's packed octave/layer word
};

constexpr int kSiftDescriptorSize = 128;
using SiftDescriptor = std::array<uint8_t, kSiftDescriptorSize>;

struct ImageFeatures {
  int width = 0;  // full-resolution image size the features were found on
  int height = 0;
  int levels = 0;
  double downscale = 0;
  uint64_t options_fingerprint = 0;  // MatchOptions::FeatureFingerprint() at extraction

  std::vector<SiftKeypoint> sift;           // on level `levels - 1`
  std::vector<SiftDescriptor> descriptors;  // one per keypoint (OpenCV's SIFT is integral)
  // corners[l]: Shi-Tomasi corners of level l in that level's pixels, strongest first in
  // each grid cell.
  std::vector<std::vector<Eigen::Vector2f>> corners;

  int64_t bytes() const;
};

}  // namespace soffit
