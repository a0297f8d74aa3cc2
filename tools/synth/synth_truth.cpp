#include "tools/synth/synth_truth.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "io/atomic_file.h"

namespace soffit {
namespace {

using nlohmann::json;

json Vec(const Eigen::Vector2d& v) { return json::array({v.x(), v.y()}); }
json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

json RowMajor(const Eigen::Matrix3d& m) {
  json a = json::array();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) a.push_back(m(r, c));
  }
  return a;
}

json PoseJson(const Pose& p) {
  return {{"position", Vec(p.position)},
          {"rpy_deg", Vec(p.rpy_deg())},
          {"rotation", RowMajor(p.rotation)}};
}

// Crack geometry is rounded to 0.1 micrometre (1/5000 of a 0.5 mm pixel) to keep the file
// a third of its full-precision size; poses and homographies keep full precision.
double Round7(double x) { return std::round(x * 1e7) / 1e7; }
double Round4(double x) { return std::round(x * 1e4) / 1e4; }

Status Write(const std::filesystem::path& path, const json& j) {
  return WriteFileAtomically(path, j.dump(1) + "\n");
}

Result<json> ReadJson(const std::filesystem::path& path) {
  Result<std::string> text = ReadSmallFile(path);
  if (!text.ok()) return text.status();
  json j = json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return Status::Invalid(path.string() + ": not valid JSON");
  return j;
}

bool ReadMatrix(const json& a, Eigen::Matrix3d* m) {
  if (!a.is_array() || a.size() != 9) return false;
  for (int i = 0; i < 9; ++i) {
    if (!a[i].is_number()) return false;
    (*m)(i / 3, i % 3) = a[i].get<double>();
  }
  return true;
}

bool ReadVec3(const json& a, Eigen::Vector3d* v) {
  if (!a.is_array() || a.size() != 3) return false;
  for (int i = 0; i < 3; ++i) {
    if (!a[i].is_number()) return false;
    (*v)[i] = a[i].get<double>();
  }
  return true;
}

bool ReadPose(const json& j, Pose* p) {
  return j.is_object() && j.contains("rotation") && j.contains("position") &&
         ReadMatrix(j["rotation"], &p->rotation) && ReadVec3(j["position"], &p->position);
}

// A fingerprint of the crack geometry: the mean vertex position. A rebuild on a different
// libm that moved cracks would change it, and LoadSynthTruth reports that instead of
// handing out truth that no longer matches the images.
Eigen::Vector2d CrackCentroid(const CrackNetwork& cracks) {
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  int64_t n = 0;
  for (const SynthCrackPolyline& p : cracks.polylines()) {
    for (const Eigen::Vector2d& q : p.uv) sum += q;
    n += static_cast<int64_t>(p.uv.size());
  }
  return n > 0 ? Eigen::Vector2d(sum / static_cast<double>(n)) : sum;
}

}  // namespace

std::vector<SynthImageTruth> ImageTruthOf(const SynthLayout& layout) {
  std::vector<SynthImageTruth> out;
  for (int i = 0; i < static_cast<int>(layout.images().size()); ++i) {
    const SynthImage& im = layout.images()[i];
    const SynthInstant& in = layout.instant_of(i);
    SynthImageTruth t;
    t.index = i;
    t.path = im.path;
    t.camera = im.camera;
    t.strip = in.strip;
    t.order = in.order;
    t.world_from_rig = in.world_from_rig;
    t.world_from_camera = layout.TrueWorldFromCamera(i);
    t.canvas_from_image = layout.TrueCanvasFromImage(i);
    t.gain = im.gain;
    t.white_balance = im.white_balance;
    t.vignetting = im.vignetting;
    t.blur_px = in.blur_px;
    t.duplicate_of = layout.DuplicateOfImage(i);
    out.push_back(t);
  }
  return out;
}

Status WriteSynthTruth(const SynthScene& scene, const std::filesystem::path& truth_dir) {
  const SynthLayout& layout = scene.layout;
  const SynthSurface& surface = *scene.surface;
  const CanvasGeometry& canvas = layout.canvas();
  const std::vector<SynthImageTruth> images = ImageTruthOf(layout);

  json jimages = json::array();
  json blurred = json::array(), duplicates = json::array();
  for (const SynthImageTruth& t : images) {
    const Camera& cam = layout.cameras()[t.camera];
    // The canvas bounding box of the frame, for quick overlap queries.
    Eigen::Vector2d lo = Eigen::Vector2d::Constant(1e300), hi = -lo;
    for (double y : {0.0, 0.5, 1.0}) {
      for (double x : {0.0, 0.5, 1.0}) {
        const Eigen::Vector2d px = cam.UndistortPixel({x * (cam.width - 1), y * (cam.height - 1)});
        const Eigen::Vector2d c = ApplyHomography(t.canvas_from_image, px);
        lo = lo.cwiseMin(c);
        hi = hi.cwiseMax(c);
      }
    }
    jimages.push_back({{"index", t.index},
                       {"path", t.path},
                       {"camera", cam.id},
                       {"strip", t.strip},
                       {"order", t.order},
                       {"world_from_rig", PoseJson(t.world_from_rig)},
                       {"world_from_camera", PoseJson(t.world_from_camera)},
                       {"canvas_from_image", RowMajor(t.canvas_from_image)},
                       {"canvas_bbox", json::array({lo.x(), lo.y(), hi.x(), hi.y()})},
                       {"gain", t.gain},
                       {"white_balance", Vec(t.white_balance)},
                       {"vignetting", t.vignetting},
                       {"blurred", t.blur_px > 0},
                       {"blur_px", t.blur_px},
                       {"duplicate_of", t.duplicate_of}});
    if (t.blur_px > 0) blurred.push_back(t.index);
    if (t.duplicate_of >= 0) duplicates.push_back({{"image", t.index}, {"of", t.duplicate_of}});
  }
  SOFFIT_RETURN_IF_ERROR(Write(truth_dir / "images.json", {{"images", jimages}}));

  json jmarkers = json::array();
  for (const SynthMarker& m : surface.markers()) {
    jmarkers.push_back({{"id", m.id},
                        {"uv", Vec(m.uv)},
                        {"world", Vec(surface.plane().PointAt(m.uv.x(), m.uv.y()))},
                        {"canvas", Vec(canvas.CanvasFromUv(m.uv))},
                        {"diameter_m", m.diameter_m},
                        {"diameter_px", m.diameter_m / canvas.gsd_m}});
  }
  SOFFIT_RETURN_IF_ERROR(Write(truth_dir / "markers.json", {{"markers", jmarkers}}));

  json jlines = json::array();
  for (const StructureLine& l : surface.StructureLines()) {
    const Plane& pl = surface.plane();
    jlines.push_back({{"id", l.id},
                      {"from", Vec(l.from)},
                      {"to", Vec(l.to)},
                      {"canvas_from", Vec(canvas.CanvasFromUv(pl.UvOf(l.from)))},
                      {"canvas_to", Vec(canvas.CanvasFromUv(pl.UvOf(l.to)))}});
  }
  SOFFIT_RETURN_IF_ERROR(Write(truth_dir / "lines.json", {{"lines", jlines}}));

  json jcracks = json::array();
  const auto& polylines = surface.cracks().polylines();
  for (size_t k = 0; k < polylines.size(); ++k) {
    const SynthCrackPolyline& p = polylines[k];
    json uv = json::array(), px = json::array(), w = json::array(), wpx = json::array(),
         contrast = json::array();
    for (size_t i = 0; i < p.uv.size(); ++i) {
      const Eigen::Vector2d c = canvas.CanvasFromUv(p.uv[i]);
      uv.push_back({Round7(p.uv[i].x()), Round7(p.uv[i].y())});
      px.push_back({Round4(c.x()), Round4(c.y())});
      w.push_back(Round7(p.width_m[i]));
      wpx.push_back(Round4(p.width_m[i] / canvas.gsd_m));
      contrast.push_back(Round4(p.contrast[i]));
    }
    jcracks.push_back({{"id", k},
                       {"network", p.network},
                       {"parent", p.parent},
                       {"uv", uv},
                       {"width_m", w},
                       {"canvas", px},
                       {"width_px", wpx},
                       {"contrast", contrast}});
  }
  SOFFIT_RETURN_IF_ERROR(
      Write(truth_dir / "cracks.json",
            {{"networks", surface.cracks().network_count()}, {"polylines", jcracks}}));

  const Plane& pl = layout.plane();
  json index = {{"format", kSynthTruthFormat},
                {"version", kSynthTruthVersion},
                {"seed", layout.params().seed},
                {"params", SynthParamsToJson(layout.params())},
                {"survey", "../survey.json"},
                {"canvas",
                 {{"width", canvas.width},
                  {"height", canvas.height},
                  {"gsd_mm", canvas.gsd_m * 1000.0},
                  {"u_min", pl.u_min},
                  {"u_max", pl.u_max},
                  {"v_min", pl.v_min},
                  {"v_max", pl.v_max},
                  {"plane_height_m", pl.origin.z()}}},
                {"capture",
                 {{"distance_m", layout.distance_m()},
                  {"step_m", layout.step_m()},
                  {"baseline_m", layout.baseline_m()},
                  {"strip_spacing_m", layout.strip_spacing_m()}}},
                {"counts",
                 {{"images", images.size()},
                  {"instants", layout.instants().size()},
                  {"crack_networks", surface.cracks().network_count()},
                  {"crack_polylines", polylines.size()},
                  {"crack_vertices", surface.cracks().vertex_count()},
                  {"crack_centroid_uv", Vec(CrackCentroid(surface.cracks()))},
                  {"markers", surface.markers().size()},
                  {"lines", 2 * surface.bevels().size()}}},
                {"blurred_images", blurred},
                {"near_duplicate_images", duplicates},
                {"files",
                 {{"images", "images.json"},
                  {"markers", "markers.json"},
                  {"cracks", "cracks.json"},
                  {"lines", "lines.json"}}}};
  return Write(truth_dir / "truth.json", index);
}

Result<SynthTruth> LoadSynthTruth(const std::filesystem::path& path) {
  std::filesystem::path file = path;
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec)) {
    file = std::filesystem::exists(file / "truth" / "truth.json", ec)
               ? file / "truth" / "truth.json"
               : file / "truth.json";
  }
  const std::string name = file.string();
  Result<json> index = ReadJson(file);
  if (!index.ok()) return index.status();
  const json& j = *index;
  if (!j.is_object() || j.value("format", std::string()) != kSynthTruthFormat) {
    return Status::Invalid(name + ": format: not a soffit synthetic-survey truth file");
  }
  if (!j.contains("version") || !j["version"].is_number_integer() ||
      j["version"].get<int>() != kSynthTruthVersion) {
    return Status::Invalid(name + ": version: expected " + std::to_string(kSynthTruthVersion));
  }
  if (!j.contains("params")) return Status::Invalid(name + ": params: missing");
  Result<SynthParams> params = SynthParamsFromJson(j["params"]);
  if (!params.ok()) return Status::Invalid(name + ": " + params.status().message());

  Result<SynthScene> scene = BuildSynthScene(*params);
  if (!scene.ok()) return Status::Invalid(name + ": " + scene.status().message());
  SynthTruth truth;
  truth.params = *params;
  truth.canvas = scene->layout.canvas();
  truth.scene = std::move(scene).value();

  const json& jc = j.value("canvas", json::object());
  if (jc.value("width", int64_t{-1}) != truth.canvas.width ||
      jc.value("height", int64_t{-1}) != truth.canvas.height) {
    return Status::Invalid(name +
                           ": canvas: the rebuilt scene has a different canvas (truth "
                           "written by an incompatible soffit build?)");
  }

  const json& counts = j.value("counts", json::object());
  const Eigen::Vector2d centroid = CrackCentroid(truth.scene.surface->cracks());
  const json stored_centroid = counts.value("crack_centroid_uv", json::array());
  if (counts.value("crack_vertices", int64_t{-1}) != truth.scene.surface->cracks().vertex_count() ||
      !stored_centroid.is_array() || stored_centroid.size() != 2 ||
      !stored_centroid[0].is_number() || !stored_centroid[1].is_number() ||
      std::abs(stored_centroid[0].get<double>() - centroid.x()) > 1e-9 ||
      std::abs(stored_centroid[1].get<double>() - centroid.y()) > 1e-9) {
    return Status::Invalid(name +
                           ": counts: the rebuilt cracks differ from the stored ones "
                           "(truth written by an incompatible soffit build?)");
  }

  const std::filesystem::path images_file =
      file.parent_path() / j.value("files", json::object()).value("images", "images.json");
  Result<json> jimages = ReadJson(images_file);
  if (!jimages.ok()) return jimages.status();
  const json& list = (*jimages).value("images", json::array());
  const std::vector<SynthImageTruth> rebuilt = ImageTruthOf(truth.scene.layout);
  if (!list.is_array() || list.size() != rebuilt.size()) {
    return Status::Invalid(images_file.string() + ": images: count differs from the rebuilt scene");
  }
  for (size_t i = 0; i < list.size(); ++i) {
    const json& e = list[i];
    SynthImageTruth t = rebuilt[i];  // fields not parsed below come from the rebuilt scene
    const std::string where = images_file.string() + ": images[" + std::to_string(i) + "]";
    if (!e.is_object() || !ReadPose(e.value("world_from_rig", json()), &t.world_from_rig) ||
        !ReadPose(e.value("world_from_camera", json()), &t.world_from_camera) ||
        !ReadMatrix(e.value("canvas_from_image", json()), &t.canvas_from_image)) {
      return Status::Invalid(where + ": missing or malformed pose or canvas_from_image");
    }
    t.path = e.value("path", t.path);
    t.gain = e.value("gain", t.gain);
    t.vignetting = e.value("vignetting", t.vignetting);
    t.blur_px = e.value("blur_px", t.blur_px);
    t.duplicate_of = e.value("duplicate_of", t.duplicate_of);
    ReadVec3(e.value("white_balance", json()), &t.white_balance);
    const double scale = rebuilt[i].canvas_from_image.norm();
    if ((t.canvas_from_image - rebuilt[i].canvas_from_image).norm() > 1e-9 * scale) {
      return Status::Invalid(where +
                             ": canvas_from_image differs from the rebuilt scene "
                             "(truth written by an incompatible soffit build?)");
    }
    truth.images.push_back(t);
  }
  return truth;
}

}  // namespace soffit
