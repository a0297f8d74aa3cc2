#include "io/survey_json.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "io/atomic_file.h"
#include "io/json_reader.h"

namespace soffit {
namespace {

constexpr char kFormatName[] = "soffit-survey";
constexpr double kUnitTolerance = 1e-6;

std::string Quote(const std::string& s) { return "\"" + s + "\""; }

std::string FormatNumber(double v) {
  std::ostringstream ss;
  ss << v;
  return ss.str();
}

Pose ParsePose(const JsonField& f) {
  f.ExpectObject();
  return Pose::FromRpyDeg(f["position"].Vector3(), f["rpy_deg"].Vector3());
}

Camera ParseCamera(const JsonField& f) {
  f.ExpectObject();
  Camera c;
  c.id = f["id"].String();
  c.width = static_cast<int>(f["width"].Integer());
  c.height = static_cast<int>(f["height"].Integer());
  c.fx = f["fx"].Number();
  c.fy = f["fy"].Number();
  c.cx = f["cx"].Number();
  c.cy = f["cy"].Number();
  if (f.has("distortion")) {
    const JsonField d = f["distortion"];
    d.ExpectObject();
    c.k1 = d.NumberOr("k1", 0);
    c.k2 = d.NumberOr("k2", 0);
    c.p1 = d.NumberOr("p1", 0);
    c.p2 = d.NumberOr("p2", 0);
  }
  if (f.has("rig_pose")) c.rig_from_camera = ParsePose(f["rig_pose"]);
  return c;
}

Plane ParsePlane(const JsonField& f) {
  f.ExpectObject();
  Plane p;
  p.id = f.StringOr("id", "");
  p.origin = f["origin"].Vector3();
  p.u_axis = f["u_axis"].Vector3();
  p.v_axis = f["v_axis"].Vector3();
  const JsonField extent = f["extent"];
  const Eigen::Vector2d u = extent["u"].Vector2();
  const Eigen::Vector2d v = extent["v"].Vector2();
  p.u_min = u.x();
  p.u_max = u.y();
  p.v_min = v.x();
  p.v_max = v.y();
  return p;
}

Survey ParseDocument(const nlohmann::json& doc, const std::filesystem::path& manifest) {
  const std::string file = manifest.string();
  const JsonField root(&doc, file, "");
  root.ExpectObject();
  const std::string format = root["format"].String();
  if (format != kFormatName) {
    root["format"].Fail("expected " + Quote(kFormatName) + ", got " + Quote(format));
  }
  const int64_t version = root["version"].Integer();
  if (version < 1 || version > kSurveyFormatVersion) {
    root["version"].Fail("unsupported version " + std::to_string(version) +
                         " (this soffit reads version " + std::to_string(kSurveyFormatVersion) +
                         ")");
  }

  Survey s;
  s.manifest = manifest;
  s.name = root.StringOr("name", manifest.parent_path().filename().string());

  const JsonField cameras = root["cameras"];
  for (size_t i = 0; i < cameras.size(); ++i) s.cameras.push_back(ParseCamera(cameras[i]));
  std::map<std::string, int> camera_index;
  for (size_t i = 0; i < s.cameras.size(); ++i) {
    if (!camera_index.emplace(s.cameras[i].id, static_cast<int>(i)).second) {
      cameras[i]["id"].Fail("duplicate camera id " + Quote(s.cameras[i].id));
    }
  }

  const std::filesystem::path base = manifest.parent_path();
  const JsonField images = root["images"];
  for (size_t i = 0; i < images.size(); ++i) {
    const JsonField f = images[i];
    f.ExpectObject();
    SurveyImage im;
    im.path = f["path"].String();
    if (im.path.empty()) f["path"].Fail("empty path");
    im.file = std::filesystem::path(im.path).is_absolute() ? std::filesystem::path(im.path)
                                                           : base / im.path;
    const std::string camera_id = f["camera"].String();
    auto it = camera_index.find(camera_id);
    if (it == camera_index.end()) f["camera"].Fail("unknown camera id " + Quote(camera_id));
    im.camera = it->second;
    im.strip = static_cast<int>(f["strip"].Integer());
    im.order = static_cast<int>(f["order"].Integer());
    if (f.has("pose")) {
      const JsonField p = f["pose"];
      PoseEstimate est;
      est.world_from_rig = ParsePose(p);
      if (p.has("sigma_position")) est.sigma_position_m = p["sigma_position"].Vector3();
      if (p.has("sigma_rpy_deg")) est.sigma_rpy_deg = p["sigma_rpy_deg"].Vector3();
      im.rough_pose = est;
    }
    s.images.push_back(std::move(im));
  }

  if (root.has("surface")) {
    const JsonField surface = root["surface"];
    surface.ExpectObject();
    if (surface.has("planes")) {
      const JsonField planes = surface["planes"];
      for (size_t i = 0; i < planes.size(); ++i) s.planes.push_back(ParsePlane(planes[i]));
    }
    if (surface.has("lines")) {
      const JsonField lines = surface["lines"];
      for (size_t i = 0; i < lines.size(); ++i) {
        lines[i].ExpectObject();
        s.lines.push_back(
            {lines[i].StringOr("id", ""), lines[i]["from"].Vector3(), lines[i]["to"].Vector3()});
      }
    }
  }
  if (root.has("markers")) {
    const JsonField markers = root["markers"];
    for (size_t i = 0; i < markers.size(); ++i) {
      const JsonField m = markers[i];
      m.ExpectObject();
      s.markers.push_back({m["id"].String(), m["position"].Vector3(), m.NumberOr("diameter_m", 0)});
    }
  }
  if (root.has("output")) {
    const JsonField out = root["output"];
    out.ExpectObject();
    s.output.gsd_mm = out.NumberOr("gsd_mm", s.output.gsd_mm);
    s.output.tile_size = static_cast<int>(out.IntegerOr("tile_size", s.output.tile_size));
  }
  return s;
}

// Collects the first semantic fault, phrased like JsonField errors: "FILE: PATH: message".
class Validator {
 public:
  explicit Validator(const Survey& s) : file_(s.manifest.string()) {}
  bool failed() const { return !status_.ok(); }
  Status status() const { return status_; }

  void Require(bool ok, const std::string& path, const std::string& message) {
    if (!ok && status_.ok()) status_ = Status::Invalid(file_ + ": " + path + ": " + message);
  }
  void Positive(double v, const std::string& path) {
    Require(std::isfinite(v) && v > 0, path, "must be positive, got " + FormatNumber(v));
  }
  void Finite(const Eigen::Vector3d& v, const std::string& path) {
    Require(v.allFinite(), path, "must be finite numbers");
  }

 private:
  std::string file_;
  Status status_;
};

void ValidatePlane(Validator& v, const Plane& p, const std::string& path) {
  v.Finite(p.origin, path + ".origin");
  v.Finite(p.u_axis, path + ".u_axis");
  v.Finite(p.v_axis, path + ".v_axis");
  v.Require(std::abs(p.u_axis.norm() - 1) < kUnitTolerance, path + ".u_axis",
            "not a unit vector (length " + FormatNumber(p.u_axis.norm()) + ")");
  v.Require(std::abs(p.v_axis.norm() - 1) < kUnitTolerance, path + ".v_axis",
            "not a unit vector (length " + FormatNumber(p.v_axis.norm()) + ")");
  v.Require(std::abs(p.u_axis.dot(p.v_axis)) < kUnitTolerance, path + ".v_axis",
            "not orthogonal to u_axis (dot product " + FormatNumber(p.u_axis.dot(p.v_axis)) +
                ")");
  v.Require(std::isfinite(p.u_min) && std::isfinite(p.u_max) && p.u_max > p.u_min,
            path + ".extent.u", "must be [min, max] with max > min");
  v.Require(std::isfinite(p.v_min) && std::isfinite(p.v_max) && p.v_max > p.v_min,
            path + ".extent.v", "must be [min, max] with max > min");
}

}  // namespace

Status ValidateSurvey(const Survey& s) {
  Validator v(s);
  v.Require(!s.cameras.empty(), "cameras", "at least one camera is required");
  std::set<std::string> camera_ids;
  for (size_t i = 0; i < s.cameras.size(); ++i) {
    const Camera& c = s.cameras[i];
    const std::string path = "cameras[" + std::to_string(i) + "]";
    v.Require(!c.id.empty(), path + ".id", "empty camera id");
    v.Require(camera_ids.insert(c.id).second, path + ".id", "duplicate camera id " + Quote(c.id));
    v.Positive(c.width, path + ".width");
    v.Positive(c.height, path + ".height");
    // fx = fy = 0 marks intrinsics as unknown (folder form); otherwise both must be positive.
    if (c.fx != 0 || c.fy != 0) {
      v.Positive(c.fx, path + ".fx");
      v.Positive(c.fy, path + ".fy");
    }
    v.Require(std::isfinite(c.cx) && std::isfinite(c.cy), path + ".cx",
              "principal point must be finite");
    v.Require(std::isfinite(c.k1) && std::isfinite(c.k2) && std::isfinite(c.p1) &&
                  std::isfinite(c.p2),
              path + ".distortion", "must be finite numbers");
    v.Finite(c.rig_from_camera.position, path + ".rig_pose.position");
    v.Require(c.rig_from_camera.rotation.allFinite(), path + ".rig_pose.rpy_deg",
              "must be finite numbers");
  }

  v.Require(!s.images.empty(), "images", "at least one image is required");
  std::map<std::string, size_t> seen_paths;
  std::map<std::tuple<int, int, int>, size_t> seen_slots;
  const bool any_pose = std::any_of(s.images.begin(), s.images.end(),
                                    [](const SurveyImage& im) { return im.rough_pose.has_value(); });
  for (size_t i = 0; i < s.images.size(); ++i) {
    const SurveyImage& im = s.images[i];
    const std::string path = "images[" + std::to_string(i) + "]";
    v.Require(im.camera >= 0 && im.camera < static_cast<int>(s.cameras.size()), path + ".camera",
              "unknown camera");
    v.Require(im.strip >= 0, path + ".strip", "must be >= 0, got " + std::to_string(im.strip));
    v.Require(im.order >= 0, path + ".order", "must be >= 0, got " + std::to_string(im.order));
    const std::string key = im.file.lexically_normal().string();
    auto [it, fresh] = seen_paths.emplace(key, i);
    v.Require(fresh, path + ".path",
              "duplicate image path " + Quote(im.path) + " (also images[" +
                  std::to_string(it->second) + "])");
    auto [slot, fresh_slot] = seen_slots.emplace(std::make_tuple(im.strip, im.order, im.camera), i);
    v.Require(fresh_slot, path + ".order",
              "strip " + std::to_string(im.strip) + " order " + std::to_string(im.order) +
                  " already has an image from this camera (images[" +
                  std::to_string(slot->second) + "])");
    if (any_pose) {
      v.Require(im.rough_pose.has_value(), path + ".pose",
                "missing, but other images have one (give every image a pose, or none)");
    }
    if (im.rough_pose) {
      const PoseEstimate& p = *im.rough_pose;
      v.Finite(p.world_from_rig.position, path + ".pose.position");
      v.Require(p.world_from_rig.rotation.allFinite(), path + ".pose.rpy_deg",
                "must be finite numbers");
      for (int k = 0; k < 3; ++k) {
        v.Positive(p.sigma_position_m[k], path + ".pose.sigma_position[" + std::to_string(k) + "]");
        v.Positive(p.sigma_rpy_deg[k], path + ".pose.sigma_rpy_deg[" + std::to_string(k) + "]");
      }
    }
  }

  if (any_pose) {
    v.Require(!s.planes.empty(), "surface.planes",
              "a survey with poses needs at least one plane to project onto");
  }
  for (size_t i = 0; i < s.planes.size(); ++i) {
    ValidatePlane(v, s.planes[i], "surface.planes[" + std::to_string(i) + "]");
  }
  for (size_t i = 0; i < s.lines.size(); ++i) {
    const std::string path = "surface.lines[" + std::to_string(i) + "]";
    v.Finite(s.lines[i].from, path + ".from");
    v.Finite(s.lines[i].to, path + ".to");
    v.Require((s.lines[i].to - s.lines[i].from).norm() > 0, path, "zero-length line");
  }
  std::set<std::string> marker_ids;
  for (size_t i = 0; i < s.markers.size(); ++i) {
    const std::string path = "markers[" + std::to_string(i) + "]";
    v.Require(marker_ids.insert(s.markers[i].id).second, path + ".id",
              "duplicate marker id " + Quote(s.markers[i].id));
    v.Finite(s.markers[i].position, path + ".position");
    v.Require(std::isfinite(s.markers[i].diameter_m) && s.markers[i].diameter_m >= 0,
              path + ".diameter_m", "must be >= 0");
  }
  v.Positive(s.output.gsd_mm, "output.gsd_mm");
  v.Require(s.output.tile_size >= 16 && s.output.tile_size % 16 == 0, "output.tile_size",
            "must be a positive multiple of 16 (TIFF tiles), got " +
                std::to_string(s.output.tile_size));
  return v.status();
}

Result<Survey> ParseSurvey(const std::string& json_text, const std::filesystem::path& manifest) {
  Result<nlohmann::json> parsed = ParseJsonText(json_text, manifest.string());
  if (!parsed.ok()) return parsed.status();
  const nlohmann::json doc = std::move(parsed).value();
  try {
    Survey s = ParseDocument(doc, manifest);
    SOFFIT_RETURN_IF_ERROR(ValidateSurvey(s));
    return s;
  } catch (const StatusError& e) {
    return e.status();
  }
}

Result<Survey> LoadSurvey(const std::filesystem::path& manifest) {
  Result<std::string> text = ReadSmallFile(manifest);
  if (!text.ok()) return text.status();
  return ParseSurvey(*text, manifest);
}

std::string SurveyToJson(const Survey& s) {
  using J = nlohmann::ordered_json;
  auto vec3 = [](const Eigen::Vector3d& v) { return J::array({v.x(), v.y(), v.z()}); };
  auto pose = [&](const Pose& p) {
    return J{{"position", vec3(p.position)}, {"rpy_deg", vec3(p.rpy_deg())}};
  };
  J doc;
  doc["format"] = kFormatName;
  doc["version"] = kSurveyFormatVersion;
  doc["name"] = s.name;
  J cameras = J::array();
  for (const Camera& c : s.cameras) {
    cameras.push_back({{"id", c.id},
                       {"width", c.width},
                       {"height", c.height},
                       {"fx", c.fx},
                       {"fy", c.fy},
                       {"cx", c.cx},
                       {"cy", c.cy},
                       {"distortion", {{"k1", c.k1}, {"k2", c.k2}, {"p1", c.p1}, {"p2", c.p2}}},
                       {"rig_pose", pose(c.rig_from_camera)}});
  }
  doc["cameras"] = cameras;
  J images = J::array();
  for (const SurveyImage& im : s.images) {
    J j = {{"path", im.path},
           {"camera", s.cameras.at(im.camera).id},
           {"strip", im.strip},
           {"order", im.order}};
    if (im.rough_pose) {
      J p = pose(im.rough_pose->world_from_rig);
      p["sigma_position"] = vec3(im.rough_pose->sigma_position_m);
      p["sigma_rpy_deg"] = vec3(im.rough_pose->sigma_rpy_deg);
      j["pose"] = p;
    }
    images.push_back(j);
  }
  doc["images"] = images;
  J planes = J::array();
  for (const Plane& p : s.planes) {
    planes.push_back({{"id", p.id},
                      {"origin", vec3(p.origin)},
                      {"u_axis", vec3(p.u_axis)},
                      {"v_axis", vec3(p.v_axis)},
                      {"extent", {{"u", {p.u_min, p.u_max}}, {"v", {p.v_min, p.v_max}}}}});
  }
  J lines = J::array();
  for (const StructureLine& l : s.lines) {
    lines.push_back({{"id", l.id}, {"from", vec3(l.from)}, {"to", vec3(l.to)}});
  }
  doc["surface"] = {{"planes", planes}, {"lines", lines}};
  J markers = J::array();
  for (const Marker& m : s.markers) {
    markers.push_back({{"id", m.id}, {"position", vec3(m.position)}, {"diameter_m", m.diameter_m}});
  }
  doc["markers"] = markers;
  doc["output"] = {{"gsd_mm", s.output.gsd_mm}, {"tile_size", s.output.tile_size}};
  return doc.dump(2) + "\n";
}

Status SaveSurvey(const Survey& survey, const std::filesystem::path& manifest) {
  return WriteFileAtomically(manifest, SurveyToJson(survey));
}

}  // namespace soffit
