#include "tools/synth/synth_params.h"

#include <cmath>
#include <sstream>

namespace soffit {
namespace {

// One list of fields serves both directions of the JSON mapping, so they cannot drift apart.
template <typename P, typename F>
void ForEachField(P& p, F&& f) {
  f("preset", p.preset);
  f("seed", p.seed);
  f("strips", p.strips);
  f("frames", p.frames);
  f("cameras", p.cameras);
  f("width", p.width);
  f("height", p.height);
  f("gsd_mm", p.gsd_mm);
  f("hfov_deg", p.hfov_deg);
  f("overlap", p.overlap);
  f("side_overlap", p.side_overlap);
  f("k1", p.k1);
  f("k2", p.k2);
  f("duplicates", p.duplicates);
  f("blurred", p.blurred);
  f("exposure_drift", p.exposure_drift);
  f("white_balance_drift", p.white_balance_drift);
  f("vignetting", p.vignetting);
  f("sensor_noise", p.sensor_noise);
  f("jitter_along", p.jitter_along);
  f("pose_wobble_m", p.pose_wobble_m);
  f("pose_wobble_deg", p.pose_wobble_deg);
  f("rough_sigma_along_m", p.rough_sigma_along_m);
  f("rough_sigma_across_m", p.rough_sigma_across_m);
  f("rough_sigma_up_m", p.rough_sigma_up_m);
  f("rough_sigma_deg", p.rough_sigma_deg);
  f("crack_density", p.crack_density);
  f("min_cracks", p.min_cracks);
  f("marker_spacing_m", p.marker_spacing_m);
  f("marker_diameter_m", p.marker_diameter_m);
  f("bevels", p.bevels);
  f("board_width_m", p.board_width_m);
  f("format", p.format);
  f("jpeg_quality", p.jpeg_quality);
}

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

Status InRange(const char* flag, double value, double lo, double hi) {
  if (!std::isfinite(value) || value < lo || value > hi) {
    return Status::Invalid(std::string(flag) + ": " + Num(value) + " is outside [" + Num(lo) +
                           ", " + Num(hi) + "]");
  }
  return Status::Ok();
}

}  // namespace

Status SynthParams::Check() const {
  SOFFIT_RETURN_IF_ERROR(InRange("--strips", strips, 1, 1000));
  SOFFIT_RETURN_IF_ERROR(InRange("--frames", frames, 2, 100000));
  SOFFIT_RETURN_IF_ERROR(InRange("--cameras", cameras, 1, 8));
  SOFFIT_RETURN_IF_ERROR(InRange("--width", width, 64, 20000));
  SOFFIT_RETURN_IF_ERROR(InRange("--height", height, 64, 20000));
  SOFFIT_RETURN_IF_ERROR(InRange("--gsd-mm", gsd_mm, 0.01, 100));
  SOFFIT_RETURN_IF_ERROR(InRange("--hfov-deg", hfov_deg, 10, 120));
  SOFFIT_RETURN_IF_ERROR(InRange("--overlap", overlap, 0.05, 0.95));
  SOFFIT_RETURN_IF_ERROR(InRange("--side-overlap", side_overlap, 0.0, 0.9));
  SOFFIT_RETURN_IF_ERROR(InRange("--k1", k1, -0.3, 0.3));
  SOFFIT_RETURN_IF_ERROR(InRange("--k2", k2, -0.3, 0.3));
  // Camera::Undistort is a fixed-point iteration; it needs the distortion to stay moderate
  // over the whole frame, corners included.
  const double half_diag = 0.5 * std::hypot(width, height);
  const double fx = 0.5 * width / std::tan(0.5 * hfov_deg * 3.14159265358979323846 / 180.0);
  const double r2 = (half_diag / fx) * (half_diag / fx);
  if (std::abs(k1) * r2 + std::abs(k2) * r2 * r2 > 0.25) {
    return Status::Invalid("--k1/--k2: distortion too strong for --hfov-deg " + Num(hfov_deg) +
                           " (more than 25% at the image corners)");
  }
  SOFFIT_RETURN_IF_ERROR(
      InRange("--duplicates", duplicates, 0, static_cast<double>(strips) * (frames - 1)));
  SOFFIT_RETURN_IF_ERROR(InRange("--blurred", blurred, 0, static_cast<double>(strips) * frames));
  SOFFIT_RETURN_IF_ERROR(InRange("--exposure-drift", exposure_drift, 0, 1));
  SOFFIT_RETURN_IF_ERROR(InRange("--white-balance-drift", white_balance_drift, 0, 0.5));
  SOFFIT_RETURN_IF_ERROR(InRange("--vignetting", vignetting, 0, 0.9));
  SOFFIT_RETURN_IF_ERROR(InRange("--sensor-noise", sensor_noise, 0, 10));
  SOFFIT_RETURN_IF_ERROR(InRange("--jitter-along", jitter_along, 0, 0.3));
  SOFFIT_RETURN_IF_ERROR(InRange("--pose-wobble-m", pose_wobble_m, 0, 0.5));
  SOFFIT_RETURN_IF_ERROR(InRange("--pose-wobble-deg", pose_wobble_deg, 0, 5));
  SOFFIT_RETURN_IF_ERROR(InRange("--rough-sigma-along-m", rough_sigma_along_m, 0, 10));
  SOFFIT_RETURN_IF_ERROR(InRange("--rough-sigma-across-m", rough_sigma_across_m, 0, 10));
  SOFFIT_RETURN_IF_ERROR(InRange("--rough-sigma-up-m", rough_sigma_up_m, 0, 10));
  SOFFIT_RETURN_IF_ERROR(InRange("--rough-sigma-deg", rough_sigma_deg, 0, 20));
  SOFFIT_RETURN_IF_ERROR(InRange("--crack-density", crack_density, 0, 100));
  SOFFIT_RETURN_IF_ERROR(InRange("--min-cracks", min_cracks, 0, 100000));
  SOFFIT_RETURN_IF_ERROR(InRange("--marker-diameter-m", marker_diameter_m, 0.005, 1));
  SOFFIT_RETURN_IF_ERROR(
      InRange("--marker-spacing-m", marker_spacing_m, 3 * marker_diameter_m, 1000));
  SOFFIT_RETURN_IF_ERROR(InRange("--bevels", bevels, 0, 20));
  SOFFIT_RETURN_IF_ERROR(InRange("--board-width-m", board_width_m, 0.02, 10));
  if (format != "jpg" && format != "png") {
    return Status::Invalid("--format: \"" + format + "\" is not one of jpg, png");
  }
  SOFFIT_RETURN_IF_ERROR(InRange("--jpeg-quality", jpeg_quality, 1, 100));
  return Status::Ok();
}

Result<SynthParams> SynthPreset(const std::string& name) {
  SynthParams p;
  p.preset = name;
  if (name == "tiny") {
    // Small enough to generate in about a second. The rig stands 0.26 m from the soffit
    // instead of 1.2 m, so the path wobble and the rough-pose noise are scaled down with the
    // footprint to stay as large relative to a frame as on a real survey.
    p.pose_wobble_m = 0.002;
    p.rough_sigma_along_m = 0.04;
    p.rough_sigma_across_m = 0.01;
    p.rough_sigma_up_m = 0.01;
    p.marker_spacing_m = 0.25;
    p.marker_diameter_m = 0.04;
    return p;
  }
  if (name == "demo" || name == "large") {
    p.width = 3000;
    p.height = 2000;
    p.marker_spacing_m = 1.0;
    if (name == "demo") {
      p.strips = 2;
      p.frames = 25;
      p.duplicates = 2;
      p.blurred = 2;
    } else {
      p.strips = 4;
      p.frames = 130;
      p.duplicates = 10;
      p.blurred = 10;
    }
    return p;
  }
  return Status::Invalid("--preset: \"" + name + "\" is not one of tiny, demo, large");
}

nlohmann::json SynthParamsToJson(const SynthParams& params) {
  nlohmann::json j = nlohmann::json::object();
  ForEachField(params, [&](const char* key, const auto& value) { j[key] = value; });
  return j;
}

Result<SynthParams> SynthParamsFromJson(const nlohmann::json& j) {
  if (!j.is_object()) return Status::Invalid("params: expected an object");
  SynthParams p;
  std::string error;
  ForEachField(p, [&](const char* key, auto& value) {
    if (!error.empty() || !j.contains(key)) return;
    try {
      j.at(key).get_to(value);
    } catch (const nlohmann::json::exception&) {
      error = std::string("params.") + key + ": wrong type";
    }
  });
  if (!error.empty()) return Status::Invalid(error);
  SOFFIT_RETURN_IF_ERROR(p.Check());
  return p;
}

}  // namespace soffit
