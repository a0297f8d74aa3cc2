#include "engine/match/survey_image_cache.h"

#include <algorithm>
#include <utility>

#include <opencv2/imgproc.hpp>
#include <tbb/parallel_for.h>

#include "engine/check.h"

namespace soffit {

bool NeedsUndistortion(const Camera& c) {
  return c.has_distortion() && c.fx > 0 && c.fy > 0 && c.width > 0 && c.height > 0;
}

Undistorter::Undistorter(const Camera& camera) {
  SOFFIT_CHECK(camera.width > 0 && camera.height > 0,
               "camera " << camera.id << ": no image size to undistort");
  cv::Mat map_x(camera.height, camera.width, CV_32FC1);
  cv::Mat map_y(camera.height, camera.width, CV_32FC1);
  tbb::parallel_for(0, camera.height, [&](int y) {
    float* mx = map_x.ptr<float>(y);
    float* my = map_y.ptr<float>(y);
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector2d d = camera.DistortPixel(Eigen::Vector2d(x, y));
      mx[x] = static_cast<float>(d.x());
      my[x] = static_cast<float>(d.y());
    }
  });
  cv::convertMaps(map_x, map_y, xy_, fraction_, CV_16SC2, false);
}

GrayImage Undistorter::Apply(const GrayImage& recorded) const {
  SOFFIT_CHECK(recorded.width() == xy_.cols && recorded.height() == xy_.rows,
               "a " << recorded.width() << "x" << recorded.height() << " image for a " << xy_.cols
                    << "x" << xy_.rows << " camera");
  const cv::Mat src(recorded.height(), recorded.width(), CV_8UC1,
                    const_cast<uint8_t*>(recorded.data()));
  GrayImage out(recorded.width(), recorded.height());
  cv::Mat dst(out.height(), out.width(), CV_8UC1, out.mutable_data());
  // Replicated, not black: a pixel the lens put just outside the sensor would otherwise give
  // the frame's edge a false contrast step for the corner detector.
  cv::remap(src, dst, xy_, fraction_, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  SOFFIT_CHECK(dst.data == out.data(), "cv::remap reallocated its output");
  return out;
}

int64_t Undistorter::bytes() const {
  return static_cast<int64_t>(xy_.total() * xy_.elemSize() +
                              fraction_.total() * fraction_.elemSize());
}

SurveyImageCache::SurveyImageCache(int capacity, Loader load)
    : capacity_(capacity), load_(std::move(load)) {
  SOFFIT_CHECK(capacity >= 1, "cache capacity " << capacity);
}

void SurveyImageCache::Prepare(const std::vector<int>& images) {
  SOFFIT_CHECK(static_cast<int>(images.size()) <= capacity_,
               images.size() << " images for a cache of " << capacity_);
  ++clock_;
  std::vector<int> missing;
  for (int i : images) {
    auto it = slots_.find(i);
    if (it == slots_.end()) {
      missing.push_back(i);
    } else {
      it->second.last_used = clock_;
    }
  }
  // Evict before loading, so the images alive never exceed the capacity. A linear scan: the
  // capacity is tens of images.
  while (static_cast<int>(slots_.size() + missing.size()) > capacity_) {
    auto oldest = slots_.end();
    for (auto it = slots_.begin(); it != slots_.end(); ++it) {
      if (it->second.last_used != clock_ &&
          (oldest == slots_.end() || it->second.last_used < oldest->second.last_used)) {
        oldest = it;
      }
    }
    SOFFIT_CHECK(oldest != slots_.end(), "nothing to evict");
    slots_.erase(oldest);
  }
  std::vector<std::unique_ptr<const LoadedImage>> loaded(missing.size());
  tbb::parallel_for(size_t{0}, missing.size(), [&](size_t k) { loaded[k] = load_(missing[k]); });
  for (size_t k = 0; k < missing.size(); ++k) {
    SOFFIT_CHECK(loaded[k] != nullptr, "image " << missing[k] << " did not load");
    slots_[missing[k]] = Slot{std::move(loaded[k]), clock_};
  }
  loads_ += static_cast<int>(missing.size());
  peak_ = std::max(peak_, static_cast<int>(slots_.size()));
}

const LoadedImage& SurveyImageCache::at(int image) const {
  auto it = slots_.find(image);
  SOFFIT_CHECK(it != slots_.end(), "image " << image << " is not in the cache");
  return *it->second.image;
}

}  // namespace soffit
