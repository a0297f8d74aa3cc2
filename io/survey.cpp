#include "io/survey.h"

#include <algorithm>
#include <set>

namespace soffit {

bool Survey::has_poses() const {
  if (planes.empty() || images.empty()) return false;
  return std::all_of(images.begin(), images.end(),
                     [](const SurveyImage& im) { return im.rough_pose.has_value(); });
}

std::vector<int> Survey::strip_ids() const {
  std::set<int> ids;
  for (const auto& im : images) ids.insert(im.strip);
  return {ids.begin(), ids.end()};
}

int Survey::strip_count() const { return static_cast<int>(strip_ids().size()); }

int Survey::CameraIndex(const std::string& id) const {
  for (size_t i = 0; i < cameras.size(); ++i) {
    if (cameras[i].id == id) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace soffit
