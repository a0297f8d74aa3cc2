// The survey driver's images in memory (internal to engine/match): lens undistortion, and the
// bounded, least-recently-used set of loaded images (pyramid and features) that MatchSurvey
// sweeps over the survey.
//
// Why an LRU of whole pyramids and not a tile cache: the matcher's guided search reads
// patches anywhere in both images of a pair, and a survey's pairs are local in capture order,
// so a small set of recently used images serves nearly every pair; the sweep order
// (survey_matching.cpp) keeps it that way.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <unordered_map>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/match/gray_image.h"
#include "engine/match/image_features.h"
#include "engine/match/image_pyramid.h"
#include "io/camera.h"

namespace soffit {

// True when images of `camera` must be undistorted before matching: it has distortion and a
// usable calibration (the folder form's cameras have fx = 0 and none).
bool NeedsUndistortion(const Camera& camera);

// One camera's undistortion: for every pixel of the undistorted image (same size and K), the
// recorded image sampled where the lens put it (Camera::DistortPixel), bilinear, the frame's
// edge replicated. The table is OpenCV's fixed-point remap form, 6 bytes per pixel, built once
// in the constructor (in parallel); cv::remap rounds a float table to the same 1/32 pixel,
// so this loses nothing against 8 bytes of floats.
// Thread safety: Apply() is const and reentrant.
class Undistorter {
 public:
  explicit Undistorter(const Camera& camera);
  // `recorded` must be the camera's size.
  GrayImage Apply(const GrayImage& recorded) const;
  int64_t bytes() const;

 private:
  cv::Mat xy_;        // CV_16SC2: integer source position
  cv::Mat fraction_;  // CV_16UC1: index of the 1/32-pixel interpolation weights
};

// What the matcher needs of one image: its undistorted pyramid and that pyramid's features.
struct LoadedImage {
  ImagePyramid pyramid;
  ImageFeatures features;
};

// At most `capacity` loaded images. Prepare() makes a set of images resident: it evicts the
// least recently used others first (so the images alive never exceed the capacity), then
// loads the missing ones in parallel on TBB's pool through the loader, which may throw (the
// exception leaves Prepare and the cache stays consistent, without the failed images).
// Thread safety: Prepare() from one thread at a time, while no at() runs; at() from any
// number of threads between Prepare() calls. Memory: `capacity` pyramids and features, plus
// each loading task's scratch.
class SurveyImageCache {
 public:
  using Loader = std::function<std::unique_ptr<const LoadedImage>(int image)>;
  SurveyImageCache(int capacity, Loader load);

  int capacity() const { return capacity_; }
  // `images` distinct, at most capacity() of them.
  void Prepare(const std::vector<int>& images);
  // The image must be resident (in the last Prepare()'s set, or not evicted since).
  const LoadedImage& at(int image) const;

  int loads() const { return loads_; }  // images loaded so far
  int peak() const { return peak_; }    // most images resident at once

 private:
  struct Slot {
    std::unique_ptr<const LoadedImage> image;
    uint64_t last_used = 0;
  };
  int capacity_;
  Loader load_;
  std::unordered_map<int, Slot> slots_;
  uint64_t clock_ = 0;
  int loads_ = 0;
  int peak_ = 0;
};

}  // namespace soffit
