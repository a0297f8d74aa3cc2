#include "engine/align/alignment_json.h"

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "io/atomic_file.h"
#include "io/json_reader.h"

namespace soffit {
namespace {

using J = nlohmann::ordered_json;

constexpr double kUnitTolerance = 1e-6;      // plane axes, as survey.json
constexpr double kRotationTolerance = 1e-9;  // |R^T R - I|: far above rounding, far below error
// Roll/pitch/yaw next to a rotation must give the same rotation to within this angle. Far
// above what a double round trip through RpyDegFromRotation loses away from pitch ±90°.
constexpr double kRpyAgreementDeg = 1e-6;
constexpr double kNormalisedTolerance = 1e-9;  // canvas_from_image(2, 2) == 1

std::string Quote(const std::string& s) { return "\"" + s + "\""; }

std::string FormatNumber(double v) {
  std::ostringstream ss;
  ss << v;
  return ss.str();
}

// The angle between two rotations, from the Frobenius norm of their difference
// (|R1 - R2| = 2 sqrt(2) sin(theta / 2)), which stays accurate for tiny angles where the
// trace formula does not.
double AngleBetweenDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const double s = std::min(1.0, (a - b).norm() / (2.0 * std::sqrt(2.0)));
  return RadToDeg(2.0 * std::asin(s));
}

// Empty when `r` is a proper rotation; otherwise what is wrong with it.
std::string RotationFault(const Eigen::Matrix3d& r) {
  if (!r.allFinite()) return "must be finite numbers";
  const double off = (r.transpose() * r - Eigen::Matrix3d::Identity()).norm();
  if (off > kRotationTolerance) {
    return "not a rotation matrix (R^T R differs from the identity by " + FormatNumber(off) + ")";
  }
  if (r.determinant() < 0) return "not a rotation matrix (a reflection: determinant -1)";
  return "";
}

// ---- parsing -------------------------------------------------------------------------------

int Int(const JsonField& f) {
  const int64_t v = f.Integer();
  if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) {
    f.Fail("out of range, got " + std::to_string(v));
  }
  return static_cast<int>(v);
}

Eigen::Matrix3d ParseMatrix(const JsonField& f) {
  f.ExpectArray();
  if (f.size() != 9) f.Fail("expected 9 numbers, got " + std::to_string(f.size()));
  Eigen::Matrix3d m;
  for (size_t i = 0; i < 9; ++i) m(i / 3, i % 3) = f[i].Number();
  return m;
}

Pose ParsePose(const JsonField& f) {
  f.ExpectObject();
  Pose p;
  p.position = f["position"].Vector3();
  const bool has_rotation = f.has("rotation");
  const bool has_rpy = f.has("rpy_deg");
  if (!has_rotation && !has_rpy) f.Fail("missing rotation (give \"rotation\" or \"rpy_deg\")");
  if (has_rotation) {
    p.rotation = ParseMatrix(f["rotation"]);
    const std::string fault = RotationFault(p.rotation);
    if (!fault.empty()) f["rotation"].Fail(fault);
  }
  if (has_rpy) {
    const Eigen::Matrix3d from_rpy = RotationFromRpyDeg(f["rpy_deg"].Vector3());
    if (!has_rotation) {
      p.rotation = from_rpy;
    } else if (const double deg = AngleBetweenDeg(from_rpy, p.rotation); deg > kRpyAgreementDeg) {
      f["rpy_deg"].Fail("disagrees with rotation by " + FormatNumber(deg) +
                        " degrees (give one, or both the same)");
    }
  }
  return p;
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

CanvasGeometry ParseCanvas(const JsonField& f) {
  f.ExpectObject();
  CanvasGeometry c;
  c.plane = ParsePlane(f["plane"]);
  c.gsd_m = f["gsd_m"].Number();
  c.width = f["width"].Integer();
  c.height = f["height"].Integer();
  return c;
}

AlignedImage ParseImage(const JsonField& f) {
  f.ExpectObject();
  AlignedImage im;
  im.index = Int(f["index"]);
  im.path = f["path"].String();
  im.camera = Int(f["camera"]);
  im.strip = Int(f["strip"]);
  im.order = Int(f["order"]);
  im.placed = f["placed"].Bool();
  im.reason = f.StringOr("reason", "");
  if (f.has("world_from_camera")) im.world_from_camera = ParsePose(f["world_from_camera"]);
  if (f.has("world_from_rig")) im.world_from_rig = ParsePose(f["world_from_rig"]);
  // Required for placed images: operator[] reports it missing.
  if (im.placed || f.has("canvas_from_image")) {
    im.canvas_from_image = ParseMatrix(f["canvas_from_image"]);
  }
  return im;
}

PairResidual ParsePair(const JsonField& f) {
  f.ExpectObject();
  PairResidual p;
  p.a = Int(f["a"]);
  p.b = Int(f["b"]);
  const std::string kind = f["kind"].String();
  if (!PairKindFromName(kind, &p.kind)) {
    f["kind"].Fail("unknown pair kind " + Quote(kind) + " (expected along, rig or cross)");
  }
  p.matches = Int(f["matches"]);
  p.inlier_ratio = f["inlier_ratio"].Number();
  p.used = f["used"].Bool();
  p.dropped = f.StringOr("dropped", "");
  p.rms_px = f["rms_px"].Number();
  p.median_px = f["median_px"].Number();
  p.max_px = f["max_px"].Number();
  // Written since the pair weights; before them every used pair counted alike.
  p.weight = f.NumberOr("weight", p.used ? 1.0 : 0.0);
  return p;
}

SolverSummary ParseSolver(const JsonField& f) {
  f.ExpectObject();
  SolverSummary s;
  s.level = f["level"].String();
  s.problems = Int(f["problems"]);
  s.parameter_blocks = Int(f["parameter_blocks"]);
  s.residuals = Int(f["residuals"]);
  s.iterations = Int(f["iterations"]);
  s.initial_cost = f["initial_cost"].Number();
  s.final_cost = f["final_cost"].Number();
  s.seconds = f["seconds"].Number();
  s.termination = f.StringOr("termination", "");
  return s;
}

AlignedLens ParseLens(const JsonField& f) {
  f.ExpectObject();
  AlignedLens l;
  l.camera = Int(f["camera"]);
  l.focal_px = f["focal_px"].Number();
  l.cx = f["cx"].Number();
  l.cy = f["cy"].Number();
  l.k1 = f["k1"].Number();
  l.k2 = f.NumberOr("k2", 0);
  l.estimated = f.has("estimated") ? f["estimated"].Bool() : false;
  return l;
}

Alignment ParseDocument(const nlohmann::json& doc, const std::string& file) {
  const JsonField root(&doc, file, "");
  root.ExpectObject();
  const std::string format = root["format"].String();
  if (format != kAlignmentFormat) {
    root["format"].Fail("expected " + Quote(kAlignmentFormat) + ", got " + Quote(format));
  }
  const int64_t version = root["version"].Integer();
  if (version < 1 || version > kAlignmentFormatVersion) {
    root["version"].Fail("unsupported version " + std::to_string(version) +
                         " (this soffit reads version " + std::to_string(kAlignmentFormatVersion) +
                         ")");
  }

  Alignment a;
  a.survey_name = root.StringOr("survey_name", "");
  a.survey_manifest = root.StringOr("survey_manifest", "");
  a.posed = root["posed"].Bool();
  if (root.has("levels")) {
    const JsonField levels = root["levels"];
    for (size_t i = 0; i < levels.size(); ++i) a.levels.push_back(levels[i].String());
  }
  a.canvas = ParseCanvas(root["canvas"]);
  const JsonField images = root["images"];
  for (size_t i = 0; i < images.size(); ++i) a.images.push_back(ParseImage(images[i]));
  if (root.has("pairs")) {
    const JsonField pairs = root["pairs"];
    for (size_t i = 0; i < pairs.size(); ++i) a.pairs.push_back(ParsePair(pairs[i]));
  }
  if (root.has("dropped")) {
    const JsonField dropped = root["dropped"];
    for (size_t i = 0; i < dropped.size(); ++i) {
      dropped[i].ExpectObject();
      a.dropped.push_back({dropped[i]["what"].String(), dropped[i]["reason"].String()});
    }
  }
  if (root.has("solver")) {
    const JsonField solver = root["solver"];
    for (size_t i = 0; i < solver.size(); ++i) a.solver.push_back(ParseSolver(solver[i]));
  }
  if (root.has("lenses")) {
    const JsonField lenses = root["lenses"];
    for (size_t i = 0; i < lenses.size(); ++i) a.lenses.push_back(ParseLens(lenses[i]));
  }
  a.loop_closures = root.has("loop_closures") ? Int(root["loop_closures"]) : 0;
  a.seconds = root.NumberOr("seconds", 0);
  return a;
}

// ---- validation ----------------------------------------------------------------------------

// Collects the first semantic fault, phrased like JsonField errors: "FILE: PATH: message".
class Validator {
 public:
  explicit Validator(std::string file) : file_(std::move(file)) {}
  Status status() const { return status_; }

  void Require(bool ok, const std::string& path, const std::string& message) {
    if (!ok && status_.ok()) status_ = Status::Invalid(file_ + ": " + path + ": " + message);
  }
  void NonNegative(double v, const std::string& path) {
    Require(std::isfinite(v) && v >= 0, path, "must be >= 0, got " + FormatNumber(v));
  }
  void NonNegative(int64_t v, const std::string& path) {
    Require(v >= 0, path, "must be >= 0, got " + std::to_string(v));
  }
  void Positive(double v, const std::string& path) {
    Require(std::isfinite(v) && v > 0, path, "must be positive, got " + FormatNumber(v));
  }
  void Finite(const Eigen::Vector3d& v, const std::string& path) {
    Require(v.allFinite(), path, "must be finite numbers");
  }
  void ProperPose(const Pose& p, const std::string& path) {
    Finite(p.position, path + ".position");
    const std::string fault = RotationFault(p.rotation);
    Require(fault.empty(), path + ".rotation", fault);
  }

 private:
  std::string file_;
  Status status_;
};

void ValidateCanvas(Validator& v, const CanvasGeometry& c) {
  const Plane& p = c.plane;
  const std::string path = "canvas.plane";
  v.Finite(p.origin, path + ".origin");
  v.Finite(p.u_axis, path + ".u_axis");
  v.Finite(p.v_axis, path + ".v_axis");
  v.Require(std::abs(p.u_axis.norm() - 1) < kUnitTolerance, path + ".u_axis",
            "not a unit vector (length " + FormatNumber(p.u_axis.norm()) + ")");
  v.Require(std::abs(p.v_axis.norm() - 1) < kUnitTolerance, path + ".v_axis",
            "not a unit vector (length " + FormatNumber(p.v_axis.norm()) + ")");
  v.Require(std::abs(p.u_axis.dot(p.v_axis)) < kUnitTolerance, path + ".v_axis",
            "not orthogonal to u_axis (dot product " + FormatNumber(p.u_axis.dot(p.v_axis)) + ")");
  v.Require(std::isfinite(p.u_min) && std::isfinite(p.u_max) && p.u_max > p.u_min,
            path + ".extent.u", "must be [min, max] with max > min");
  v.Require(std::isfinite(p.v_min) && std::isfinite(p.v_max) && p.v_max > p.v_min,
            path + ".extent.v", "must be [min, max] with max > min");
  v.Positive(c.gsd_m, "canvas.gsd_m");
  v.Require(c.width > 0, "canvas.width", "must be positive, got " + std::to_string(c.width));
  v.Require(c.height > 0, "canvas.height", "must be positive, got " + std::to_string(c.height));
}

void ValidateImage(Validator& v, const AlignedImage& im, size_t i, bool posed) {
  const std::string path = "images[" + std::to_string(i) + "]";
  v.Require(im.index == static_cast<int>(i), path + ".index",
            "expected " + std::to_string(i) + " (images are in survey order), got " +
                std::to_string(im.index));
  v.Require(!im.path.empty(), path + ".path", "empty path");
  v.NonNegative(int64_t{im.camera}, path + ".camera");
  v.NonNegative(int64_t{im.strip}, path + ".strip");
  v.NonNegative(int64_t{im.order}, path + ".order");
  if (im.placed) {
    v.Require(im.reason.empty(), path + ".reason", "given for a placed image");
  } else {
    v.Require(!im.reason.empty(), path + ".reason", "an unplaced image needs a reason");
  }
  for (const auto& [pose, name] : {std::pair{&im.world_from_camera, "world_from_camera"},
                                   std::pair{&im.world_from_rig, "world_from_rig"}}) {
    const std::string field = path + "." + name;
    if (!posed) {
      v.Require(!pose->has_value(), field, "given, but the alignment is not posed");
    } else if (im.placed) {
      v.Require(pose->has_value(), field, "missing for a placed image of a posed alignment");
    }
    if (pose->has_value()) v.ProperPose(**pose, field);
  }
  if (im.placed) {
    const Eigen::Matrix3d& h = im.canvas_from_image;
    const std::string field = path + ".canvas_from_image";
    v.Require(h.allFinite(), field, "must be finite numbers");
    v.Require(std::abs(h(2, 2) - 1) <= kNormalisedTolerance, field,
              "not normalised (the last element must be 1, got " + FormatNumber(h(2, 2)) + ")");
    const double det = h.determinant();
    v.Require(std::isfinite(det) && det != 0, field, "singular (determinant 0)");
  }
}

void ValidatePair(Validator& v, const PairResidual& p, size_t i, int images) {
  const std::string path = "pairs[" + std::to_string(i) + "]";
  v.Require(
      p.a >= 0 && p.a < images, path + ".a",
      "image " + std::to_string(p.a) + " does not exist (" + std::to_string(images) + " images)");
  v.Require(
      p.b >= 0 && p.b < images, path + ".b",
      "image " + std::to_string(p.b) + " does not exist (" + std::to_string(images) + " images)");
  v.Require(p.a != p.b, path + ".b", "pairs an image with itself");
  v.NonNegative(int64_t{p.matches}, path + ".matches");
  v.Require(std::isfinite(p.inlier_ratio) && p.inlier_ratio >= 0 && p.inlier_ratio <= 1,
            path + ".inlier_ratio", "must be in [0, 1], got " + FormatNumber(p.inlier_ratio));
  if (p.used) {
    v.Require(p.dropped.empty(), path + ".dropped", "given for a used pair");
  } else {
    v.Require(!p.dropped.empty(), path + ".dropped", "an unused pair needs a reason");
  }
  v.NonNegative(p.rms_px, path + ".rms_px");
  v.NonNegative(p.median_px, path + ".median_px");
  v.NonNegative(p.max_px, path + ".max_px");
  v.Require(std::isfinite(p.weight) && p.weight >= 0 && p.weight <= 1, path + ".weight",
            "must be in [0, 1], got " + FormatNumber(p.weight));
}

void ValidateSolver(Validator& v, const SolverSummary& s, size_t i) {
  const std::string path = "solver[" + std::to_string(i) + "]";
  v.Require(!s.level.empty(), path + ".level", "empty level name");
  v.NonNegative(int64_t{s.problems}, path + ".problems");
  v.NonNegative(int64_t{s.parameter_blocks}, path + ".parameter_blocks");
  v.NonNegative(int64_t{s.residuals}, path + ".residuals");
  v.NonNegative(int64_t{s.iterations}, path + ".iterations");
  v.NonNegative(s.initial_cost, path + ".initial_cost");
  v.NonNegative(s.final_cost, path + ".final_cost");
  v.NonNegative(s.seconds, path + ".seconds");
}

// ---- writing -------------------------------------------------------------------------------

J Vec3(const Eigen::Vector3d& v) { return J::array({v.x(), v.y(), v.z()}); }

J RowMajor(const Eigen::Matrix3d& m) {
  J a = J::array();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) a.push_back(m(r, c));
  }
  return a;
}

J PoseJson(const Pose& p) {
  J j = {{"position", Vec3(p.position)}, {"rotation", RowMajor(p.rotation)}};
  // Near pitch ±90° roll and yaw are not recoverable from the matrix; leave the angles out
  // rather than write ones that a reader would reject as disagreeing.
  const Eigen::Vector3d rpy = p.rpy_deg();
  if (AngleBetweenDeg(RotationFromRpyDeg(rpy), p.rotation) <= kRpyAgreementDeg) {
    j["rpy_deg"] = Vec3(rpy);
  }
  return j;
}

}  // namespace

Status ValidateAlignment(const Alignment& a, const std::string& name_for_errors) {
  Validator v(name_for_errors);
  for (size_t i = 0; i < a.levels.size(); ++i) {
    v.Require(!a.levels[i].empty(), "levels[" + std::to_string(i) + "]", "empty level name");
  }
  ValidateCanvas(v, a.canvas);
  const int images = static_cast<int>(a.images.size());
  for (size_t i = 0; i < a.images.size(); ++i) ValidateImage(v, a.images[i], i, a.posed);
  for (size_t i = 0; i < a.pairs.size(); ++i) ValidatePair(v, a.pairs[i], i, images);
  for (size_t i = 0; i < a.dropped.size(); ++i) {
    const std::string path = "dropped[" + std::to_string(i) + "]";
    v.Require(!a.dropped[i].what.empty(), path + ".what", "empty");
    v.Require(!a.dropped[i].reason.empty(), path + ".reason", "empty");
  }
  for (size_t i = 0; i < a.solver.size(); ++i) ValidateSolver(v, a.solver[i], i);
  for (size_t i = 0; i < a.lenses.size(); ++i) {
    const AlignedLens& l = a.lenses[i];
    const std::string path = "lenses[" + std::to_string(i) + "]";
    v.Require(!a.posed, path, "a posed alignment uses the survey's calibrated cameras");
    v.NonNegative(int64_t{l.camera}, path + ".camera");
    for (size_t j = 0; j < i; ++j) {
      v.Require(a.lenses[j].camera != l.camera, path + ".camera",
                "camera " + std::to_string(l.camera) + " has a lens already");
    }
    v.Positive(l.focal_px, path + ".focal_px");
    v.Require(std::isfinite(l.cx) && std::isfinite(l.cy), path, "cx and cy must be finite");
    v.Require(std::isfinite(l.k1) && std::isfinite(l.k2), path, "k1 and k2 must be finite");
  }
  v.NonNegative(int64_t{a.loop_closures}, "loop_closures");
  v.NonNegative(a.seconds, "seconds");
  return v.status();
}

Result<Alignment> ParseAlignment(const std::string& text,
                                 const std::filesystem::path& name_for_errors) {
  const std::string name = name_for_errors.string();
  Result<nlohmann::json> parsed = ParseJsonText(text, name);
  if (!parsed.ok()) return parsed.status();
  const nlohmann::json doc = std::move(parsed).value();
  try {
    Alignment a = ParseDocument(doc, name);
    SOFFIT_RETURN_IF_ERROR(ValidateAlignment(a, name));
    return a;
  } catch (const StatusError& e) {
    return e.status();
  }
}

Result<Alignment> LoadAlignment(const std::filesystem::path& path) {
  Result<std::string> text = ReadSmallFile(path);
  if (!text.ok()) return text.status();
  return ParseAlignment(*text, path);
}

std::string AlignmentToJson(const Alignment& a) {
  J doc;
  doc["format"] = kAlignmentFormat;
  doc["version"] = kAlignmentFormatVersion;
  doc["survey_name"] = a.survey_name;
  doc["survey_manifest"] = a.survey_manifest;
  doc["posed"] = a.posed;
  doc["levels"] = a.levels;
  const Plane& p = a.canvas.plane;
  doc["canvas"] = {{"plane",
                    {{"id", p.id},
                     {"origin", Vec3(p.origin)},
                     {"u_axis", Vec3(p.u_axis)},
                     {"v_axis", Vec3(p.v_axis)},
                     {"extent", {{"u", {p.u_min, p.u_max}}, {"v", {p.v_min, p.v_max}}}}}},
                   {"gsd_m", a.canvas.gsd_m},
                   {"width", a.canvas.width},
                   {"height", a.canvas.height}};
  J images = J::array();
  for (const AlignedImage& im : a.images) {
    J j = {{"index", im.index}, {"path", im.path},   {"camera", im.camera},
           {"strip", im.strip}, {"order", im.order}, {"placed", im.placed}};
    if (!im.placed) j["reason"] = im.reason;
    if (im.world_from_camera) j["world_from_camera"] = PoseJson(*im.world_from_camera);
    if (im.world_from_rig) j["world_from_rig"] = PoseJson(*im.world_from_rig);
    if (im.placed) j["canvas_from_image"] = RowMajor(im.canvas_from_image);
    images.push_back(std::move(j));
  }
  doc["images"] = std::move(images);
  J pairs = J::array();
  for (const PairResidual& r : a.pairs) {
    J j = {{"a", r.a},
           {"b", r.b},
           {"kind", PairKindName(r.kind)},
           {"matches", r.matches},
           {"inlier_ratio", r.inlier_ratio},
           {"used", r.used}};
    if (!r.used) j["dropped"] = r.dropped;
    j["rms_px"] = r.rms_px;
    j["median_px"] = r.median_px;
    j["max_px"] = r.max_px;
    j["weight"] = r.weight;
    pairs.push_back(std::move(j));
  }
  doc["pairs"] = std::move(pairs);
  J dropped = J::array();
  for (const Dropped& d : a.dropped) dropped.push_back({{"what", d.what}, {"reason", d.reason}});
  doc["dropped"] = std::move(dropped);
  J solver = J::array();
  for (const SolverSummary& s : a.solver) {
    solver.push_back({{"level", s.level},
                      {"problems", s.problems},
                      {"parameter_blocks", s.parameter_blocks},
                      {"residuals", s.residuals},
                      {"iterations", s.iterations},
                      {"initial_cost", s.initial_cost},
                      {"final_cost", s.final_cost},
                      {"seconds", s.seconds},
                      {"termination", s.termination}});
  }
  doc["solver"] = std::move(solver);
  if (!a.lenses.empty()) {
    J lenses = J::array();
    for (const AlignedLens& l : a.lenses) {
      lenses.push_back({{"camera", l.camera},
                        {"focal_px", l.focal_px},
                        {"cx", l.cx},
                        {"cy", l.cy},
                        {"k1", l.k1},
                        {"k2", l.k2},
                        {"estimated", l.estimated}});
    }
    doc["lenses"] = std::move(lenses);
  }
  doc["loop_closures"] = a.loop_closures;
  doc["seconds"] = a.seconds;
  return doc.dump(1) + "\n";
}

Status SaveAlignment(const Alignment& alignment, const std::filesystem::path& path) {
  const Status valid = ValidateAlignment(alignment, path.string());
  if (!valid.ok()) {
    return Status::Internal("refusing to write an alignment that would not read back: " +
                            valid.message());
  }
  return WriteFileAtomically(path, AlignmentToJson(alignment));
}

}  // namespace soffit
