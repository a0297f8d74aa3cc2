#include "engine/align/align_options.h"

#include <sstream>

namespace soffit {

Status AlignOptions::SetLevels(const std::string& list) {
  AlignOptions o = *this;
  o.group = o.strip = o.plane = o.global = false;
  bool chain = false;
  std::stringstream ss(list);
  std::string name;
  int count = 0;
  while (std::getline(ss, name, ',')) {
    if (name.empty()) continue;
    ++count;
    if (name == "group") {
      o.group = true;
    } else if (name == "strip") {
      o.strip = true;
    } else if (name == "plane") {
      o.plane = true;
    } else if (name == "global") {
      o.global = true;
    } else if (name == "chain") {
      chain = true;
    } else {
      return Status::Invalid("--align-levels: unknown level '" + name +
                             "' (use group, strip, plane, global or chain)");
    }
  }
  if (count == 0) return Status::Invalid("--align-levels: no level given");
  if (chain) {
    if (o.group) return Status::Invalid("--align-levels: 'chain' replaces 'group'; give one");
    o.group = o.strip = o.plane = true;
    o.group_size = 2;
  }
  *this = o;
  return Status::Ok();
}

std::vector<std::string> AlignOptions::LevelNames() const {
  std::vector<std::string> names;
  const bool chain = group && group_size == 2;
  if (group) names.push_back(chain ? "chain" : "group");
  if (strip && group) names.push_back("strip");
  if (plane) names.push_back("plane");
  if (global) names.push_back("global");
  return names;
}

Status AlignOptions::Check() const {
  if (!group && !strip && !plane && !global) return Status::Invalid("--align-levels: no level");
  if (group_size < 2) return Status::Invalid("--group-size: must be at least 2");
  if (!(loop_closure_min_inlier_ratio >= 0 && loop_closure_min_inlier_ratio <= 1)) {
    return Status::Invalid("--loop-closure-ratio: must be in [0, 1]");
  }
  if (max_points_per_pair < 4) return Status::Invalid("--points-per-pair: must be at least 4");
  if (!(loss_scale_px > 0)) return Status::Invalid("--loss-scale: must be positive");
  if (!(line_sigma_px > 0) || !(marker_sigma_px > 0)) {
    return Status::Invalid("line and marker sigmas must be positive");
  }
  if (!(drop_pair_rms_px > 0) || !(drop_pair_factor >= 1)) {
    return Status::Invalid("--drop-pair-rms: must be positive (factor >= 1)");
  }
  if (max_drop_rounds < 0) return Status::Invalid("max_drop_rounds: must be >= 0");
  if (min_pair_points < 4) return Status::Invalid("min_pair_points: must be at least 4");
  if (max_iterations < 1) return Status::Invalid("--max-iterations: must be at least 1");
  if (threads < 0) return Status::Invalid("--threads: must be >= 0");
  if (lens_terms < 0 || lens_terms > 2) {
    return Status::Invalid("lens_terms: must be 0, 1 or 2, got " + std::to_string(lens_terms));
  }
  if (!(lens_centre_sigma > 0)) return Status::Invalid("lens_centre_sigma: must be positive");
  if (!(frame_shape_sigma > 0) || !(frame_perspective_sigma > 0)) {
    return Status::Invalid("frame_shape_sigma, frame_perspective_sigma: must be positive");
  }
  return Status::Ok();
}

}  // namespace soffit
