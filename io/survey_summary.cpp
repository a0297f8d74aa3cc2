#include "io/survey_summary.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "io/progress.h"

namespace soffit {

SurveySummary Summarize(const Survey& survey) {
  SurveySummary s;
  s.cameras = static_cast<int>(survey.cameras.size());
  s.images = static_cast<int>(survey.images.size());
  s.has_poses = survey.has_poses();
  s.planes = static_cast<int>(survey.planes.size());
  s.lines = static_cast<int>(survey.lines.size());
  s.markers = static_cast<int>(survey.markers.size());

  std::map<int, std::pair<int, std::set<int>>> strips;
  for (const SurveyImage& im : survey.images) {
    auto& [count, orders] = strips[im.strip];
    ++count;
    orders.insert(im.order);
    const Camera& c = survey.cameras[im.camera];
    s.input_megapixels += c.width * static_cast<double>(c.height) / 1e6;
  }
  for (const auto& [id, entry] : strips) {
    s.strips.push_back({id, entry.first, static_cast<int>(entry.second.size())});
  }

  const double nan = std::numeric_limits<double>::quiet_NaN();
  s.footprint_u_min = s.footprint_u_max = s.footprint_v_min = s.footprint_v_max = nan;
  if (survey.planes.empty()) return s;
  const Plane& plane = survey.planes.front();
  s.extent_u_m = plane.u_max - plane.u_min;
  s.extent_v_m = plane.v_max - plane.v_min;
  s.canvas = CanvasGeometry::ForSurvey(survey);
  const int64_t tile = survey.output.tile_size;
  s.canvas_tiles = ((s.canvas.width + tile - 1) / tile) * ((s.canvas.height + tile - 1) / tile);
  const double pixels = static_cast<double>(s.canvas.pixel_count());
  s.estimated_tiff_bytes = pixels * kJpegBytesPerPixel * 4.0 / 3.0;
  s.estimated_dzi_bytes = s.estimated_tiff_bytes * 1.1;  // overlap and per-file overhead
  s.estimated_scratch_bytes = pixels * 4.0 * 4.0 / 3.0;  // RGBA 8-bit, all levels

  if (!s.has_poses) return s;
  double umin = std::numeric_limits<double>::infinity(), umax = -umin, vmin = umin, vmax = -umin;
  for (const SurveyImage& im : survey.images) {
    const Camera& c = survey.cameras[im.camera];
    if (c.fx <= 0) continue;
    const Pose world_from_camera = im.rough_pose->world_from_rig * c.rig_from_camera;
    for (const Eigen::Vector2d& corner : {Eigen::Vector2d(0, 0), Eigen::Vector2d(c.width - 1, 0),
                                         Eigen::Vector2d(0, c.height - 1),
                                         Eigen::Vector2d(c.width - 1, c.height - 1)}) {
      Eigen::Vector3d p;
      if (!IntersectPlane(c, world_from_camera, plane, corner, &p)) continue;
      const Eigen::Vector2d uv = plane.UvOf(p);
      umin = std::min(umin, uv.x());
      umax = std::max(umax, uv.x());
      vmin = std::min(vmin, uv.y());
      vmax = std::max(vmax, uv.y());
    }
  }
  if (umin <= umax) {
    s.footprint_u_min = umin;
    s.footprint_u_max = umax;
    s.footprint_v_min = vmin;
    s.footprint_v_max = vmax;
  }
  return s;
}

nlohmann::json SummaryToJson(const SurveySummary& s) {
  nlohmann::json strips = nlohmann::json::array();
  for (const StripSummary& st : s.strips) {
    strips.push_back({{"strip", st.strip}, {"images", st.images}, {"instants", st.instants}});
  }
  nlohmann::json j = {
      {"cameras", s.cameras},
      {"images", s.images},
      {"strips", strips},
      {"has_poses", s.has_poses},
      {"planes", s.planes},
      {"structure_lines", s.lines},
      {"markers", s.markers},
      {"input_megapixels", s.input_megapixels},
  };
  if (s.canvas.width > 0) {
    j["extent_m"] = {{"u", s.extent_u_m}, {"v", s.extent_v_m}};
    j["canvas"] = {{"width", s.canvas.width},
                   {"height", s.canvas.height},
                   {"gigapixels", s.canvas.pixel_count() / 1e9},
                   {"gsd_mm", s.canvas.gsd_m * 1000},
                   {"tiles", s.canvas_tiles}};
    j["estimated_bytes"] = {{"tiff", s.estimated_tiff_bytes},
                            {"dzi", s.estimated_dzi_bytes},
                            {"scratch", s.estimated_scratch_bytes}};
  }
  if (std::isfinite(s.footprint_u_min)) {
    j["footprints_m"] = {{"u", {s.footprint_u_min, s.footprint_u_max}},
                         {"v", {s.footprint_v_min, s.footprint_v_max}}};
  }
  return j;
}

std::string SummaryToText(const Survey& survey, const SurveySummary& s) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(2);
  o << "survey   " << survey.name << " (" << survey.manifest.string() << ")\n";
  o << "cameras  " << s.cameras << ":";
  for (const Camera& c : survey.cameras) {
    o << " " << c.id << " " << c.width << "x" << c.height;
    if (c.fx > 0) o << " f=" << c.fx << "px";
  }
  o << "\n";
  o << "strips   " << s.strips.size() << ":";
  for (const StripSummary& st : s.strips) o << " [" << st.strip << "] " << st.images;
  o << " images\n";
  o << "images   " << s.images << " (" << s.input_megapixels << " megapixels in all), "
    << (s.has_poses ? "with rough poses" : "no poses (layout from matching)") << "\n";
  o << "surface  " << s.planes << " plane(s), " << s.lines << " structure line(s), " << s.markers
    << " marker(s)\n";
  if (s.canvas.width > 0) {
    o << "extent   " << s.extent_u_m << " m x " << s.extent_v_m << " m";
    if (std::isfinite(s.footprint_u_min)) {
      o << " (images cover u " << s.footprint_u_min << ".." << s.footprint_u_max << ", v "
        << s.footprint_v_min << ".." << s.footprint_v_max << ")";
    }
    o << "\n";
    o.precision(3);
    o << "canvas   " << s.canvas.width << " x " << s.canvas.height << " px = "
      << s.canvas.pixel_count() / 1e9 << " gigapixels at " << s.canvas.gsd_m * 1000
      << " mm/px, " << s.canvas_tiles << " tiles of " << survey.output.tile_size << "\n";
    o << "output   about " << FormatBytes(s.estimated_tiff_bytes) << " (pyramidal JPEG TIFF), "
      << FormatBytes(s.estimated_dzi_bytes) << " (DZI), scratch up to "
      << FormatBytes(s.estimated_scratch_bytes) << "\n";
  } else {
    o << "canvas   unknown until aligned (no surface plane in the survey)\n";
  }
  return o.str();
}

}  // namespace soffit
