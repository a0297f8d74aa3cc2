#include "tools/synth/synth_layout.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "tools/synth/footprint.h"
#include "tools/synth/synth_random.h"
#include "tools/synth/synth_surface.h"

namespace soffit {
namespace {

constexpr uint64_t kTagCameras = 101;
constexpr uint64_t kTagSelect = 102;
constexpr uint64_t kTagPath = 103;
constexpr uint64_t kTagExposure = 104;
constexpr uint64_t kTagRough = 105;
constexpr uint64_t kTagNoise = 106;

Camera NominalCamera(const SynthParams& p) {
  Camera c;
  c.width = p.width;
  c.height = p.height;
  c.fx = c.fy = 0.5 * p.width / std::tan(0.5 * DegToRad(p.hfov_deg));
  c.cx = 0.5 * (p.width - 1);
  c.cy = 0.5 * (p.height - 1);
  c.k1 = p.k1;
  c.k2 = p.k2;
  return c;
}

// The shift along `axis` at which a frame overlaps its shifted copy by `target` (of area).
double SolveShift(const Camera& camera, const Plane& plane, const Eigen::Vector3d& axis,
                  double target) {
  const Pose origin;
  const std::vector<Eigen::Vector2d> outline = FootprintOutline(camera, origin, plane);
  double extent = 0;
  for (const auto& p : outline) extent = std::max(extent, 2 * std::abs(p.dot(axis.head<2>())));
  double lo = 0, hi = extent;  // overlap(lo) = 1 > target > overlap(hi) = 0
  for (int i = 0; i < 40; ++i) {
    const double mid = 0.5 * (lo + hi);
    const Pose shifted{Eigen::Matrix3d::Identity(), mid * axis};
    const double o = FootprintOverlap(camera, origin, camera, shifted, plane, 128);
    (o > target ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// `count` distinct indices in [0, n), chosen by a seeded shuffle.
std::vector<int> Choose(SynthRandom& rng, int n, int count, const std::vector<bool>& excluded) {
  std::vector<int> pool;
  for (int i = 0; i < n; ++i) {
    if (!excluded[i]) pool.push_back(i);
  }
  for (int i = static_cast<int>(pool.size()) - 1; i > 0; --i) {
    std::swap(pool[i], pool[rng.Index(i + 1)]);
  }
  pool.resize(std::min<size_t>(pool.size(), count));
  return pool;
}

}  // namespace

Result<SynthLayout> SynthLayout::Create(const SynthParams& params) {
  SOFFIT_RETURN_IF_ERROR(params.Check());
  SynthLayout l;
  l.params_ = params;
  const SynthParams& p = params;
  const Camera nominal = NominalCamera(p);
  l.distance_m_ = nominal.fx * p.gsd_mm / 1000.0;

  Plane plane;
  plane.id = "soffit";
  plane.origin = {0, 0, l.distance_m_};
  l.step_m_ = SolveShift(nominal, plane, Eigen::Vector3d::UnitX(), p.overlap);
  l.baseline_m_ = SolveShift(nominal, plane, Eigen::Vector3d::UnitY(), p.side_overlap);
  l.strip_spacing_m_ = p.cameras * l.baseline_m_;
  double footprint_u = 0, footprint_v = 0;
  for (const auto& q : FootprintOutline(nominal, Pose(), plane)) {
    footprint_u = std::max(footprint_u, 2 * std::abs(q.x()));
    footprint_v = std::max(footprint_v, 2 * std::abs(q.y()));
  }

  // Cameras: the same model, each unit a little off nominal (as calibrated), mounted side by
  // side across the track with a small, known misalignment.
  SynthRandom crng(DeriveSeed(p.seed, kTagCameras));
  for (int c = 0; c < p.cameras; ++c) {
    Camera cam = nominal;
    cam.id = "c" + std::to_string(c);
    cam.fx *= 1 + crng.Uniform(-0.004, 0.004);
    cam.fy = cam.fx * (1 + crng.Uniform(-0.0005, 0.0005));
    cam.cx += crng.Uniform(-0.004, 0.004) * p.width;
    cam.cy += crng.Uniform(-0.004, 0.004) * p.height;
    cam.k1 *= 1 + crng.Uniform(-0.1, 0.1);
    cam.k2 *= 1 + crng.Uniform(-0.1, 0.1);
    const double offset = (c - 0.5 * (p.cameras - 1)) * l.baseline_m_;
    cam.rig_from_camera = Pose::FromRpyDeg(
        {crng.Uniform(-0.002, 0.002), offset + crng.Uniform(-0.002, 0.002),
         crng.Uniform(-0.002, 0.002)},
        {crng.Uniform(-0.2, 0.2), crng.Uniform(-0.2, 0.2), crng.Uniform(-0.2, 0.2)});
    l.cameras_.push_back(cam);
  }

  // Which nominal instants get a near-duplicate after them, and which are blurred.
  const int nominal_count = p.strips * p.frames;
  SynthRandom srng(DeriveSeed(p.seed, kTagSelect));
  std::vector<bool> excluded(nominal_count, false);
  std::vector<bool> duplicated(nominal_count, false), blurred(nominal_count, false);
  for (int i : Choose(srng, nominal_count, p.duplicates, excluded))
    duplicated[i] = excluded[i] = true;
  for (int i : Choose(srng, nominal_count, p.blurred, excluded)) blurred[i] = true;

  SynthRandom erng(DeriveSeed(p.seed, kTagExposure));
  SynthRandom rrng(DeriveSeed(p.seed, kTagRough));
  double log_gain = 0;
  const double keep = 0.9;  // exposure drift: AR(1) with stationary sigma exposure_drift
  const auto drift = [&] {
    log_gain = keep * log_gain + erng.Normal(0, p.exposure_drift * std::sqrt(1 - keep * keep));
    return log_gain;
  };
  const auto rough_of = [&](const Pose& truth) {
    PoseEstimate e;
    e.sigma_position_m = {p.rough_sigma_along_m, p.rough_sigma_across_m, p.rough_sigma_up_m};
    e.sigma_rpy_deg = Eigen::Vector3d::Constant(p.rough_sigma_deg);
    const Eigen::Vector3d dp(rrng.Normal(0, e.sigma_position_m.x()),
                             rrng.Normal(0, e.sigma_position_m.y()),
                             rrng.Normal(0, e.sigma_position_m.z()));
    const Eigen::Vector3d drpy(rrng.Normal(0, p.rough_sigma_deg), rrng.Normal(0, p.rough_sigma_deg),
                               rrng.Normal(0, p.rough_sigma_deg));
    e.world_from_rig = Pose::FromRpyDeg(truth.position + dp, truth.rpy_deg() + drpy);
    return e;
  };

  for (int s = 0; s < p.strips; ++s) {
    int order = 0;
    const double direction = s % 2 == 0 ? 1.0 : -1.0;
    for (int k = 0; k < p.frames; ++k) {
      const int n = s * p.frames + k;
      // Each nominal instant draws its path deviation from its own stream: changing the
      // number of duplicates or blurred frames leaves every other pose where it was.
      SynthRandom prng(DeriveSeed(p.seed, kTagPath, n));
      const int slot = s % 2 == 0 ? k : p.frames - 1 - k;
      SynthInstant in;
      in.strip = s;
      in.order = order++;
      const Eigen::Vector3d position(
          slot * l.step_m_ + prng.Uniform(-1, 1) * p.jitter_along * l.step_m_,
          s * l.strip_spacing_m_ + prng.Normal(0, p.pose_wobble_m),
          prng.Normal(0, p.pose_wobble_m));
      const Eigen::Vector3d rpy(prng.Normal(0, p.pose_wobble_deg),
                                prng.Normal(0, p.pose_wobble_deg),
                                prng.Normal(0, p.pose_wobble_deg));
      in.world_from_rig = Pose::FromRpyDeg(position, rpy);
      in.log_gain = drift();
      if (blurred[n]) in.blur_px = std::max(3.0, prng.Uniform(0.003, 0.008) * p.width);
      in.rough = rough_of(in.world_from_rig);
      l.instants_.push_back(in);
      if (duplicated[n]) {
        // The truck paused: the next frame is a few millimetres on, slightly re-exposed.
        SynthInstant dup = in;
        dup.order = order++;
        dup.duplicate_of = static_cast<int>(l.instants_.size()) - 1;
        dup.blur_px = 0;
        const Eigen::Vector3d moved =
            position + Eigen::Vector3d(direction * prng.Uniform(0.002, 0.01) * footprint_u, 0, 0);
        const Eigen::Vector3d turned =
            rpy + Eigen::Vector3d(prng.Normal(0, 0.05), prng.Normal(0, 0.05), prng.Normal(0, 0.05));
        dup.world_from_rig = Pose::FromRpyDeg(moved, turned);
        dup.log_gain = drift();
        dup.rough = rough_of(dup.world_from_rig);
        l.instants_.push_back(dup);
      }
    }
  }

  // Images: per-camera exposure, white balance and vignetting, plus per-instant drift.
  std::vector<double> camera_log_gain;
  std::vector<Eigen::Vector3d> camera_wb;
  std::vector<double> camera_vignetting;
  for (int c = 0; c < p.cameras; ++c) {
    camera_log_gain.push_back(erng.Normal(0, 0.03));
    camera_wb.push_back({1 + erng.Normal(0, p.white_balance_drift), 1.0,
                         1 + erng.Normal(0, p.white_balance_drift)});
    camera_vignetting.push_back(std::min(0.95, p.vignetting * erng.Uniform(0.85, 1.15)));
  }
  const int digits = p.frames + p.duplicates > 999 ? 5 : 3;
  for (size_t i = 0; i < l.instants_.size(); ++i) {
    const SynthInstant& in = l.instants_[i];
    l.first_image_of_instant_.push_back(static_cast<int>(l.images_.size()));
    for (int c = 0; c < p.cameras; ++c) {
      SynthImage im;
      im.instant = static_cast<int>(i);
      im.camera = c;
      char name[64];
      std::snprintf(name, sizeof name, "images/s%02d_f%0*d_c%d%s", in.strip, digits, in.order, c,
                    p.image_extension().c_str());
      im.path = name;
      im.gain = std::exp(in.log_gain + camera_log_gain[c] + erng.Normal(0, 0.01));
      const double drift_sigma = 0.5 * p.white_balance_drift;
      im.white_balance = camera_wb[c].cwiseProduct(
          Eigen::Vector3d(1 + erng.Normal(0, drift_sigma), 1.0, 1 + erng.Normal(0, drift_sigma)));
      im.vignetting = camera_vignetting[c];
      im.noise_seed = DeriveSeed(p.seed, kTagNoise, l.images_.size());
      l.images_.push_back(im);
    }
  }

  // The plane's extent: every footprint, plus a small margin, snapped outwards to the GSD.
  const double gsd_m = p.gsd_mm / 1000.0;
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(1e300), hi = -lo;
  for (size_t i = 0; i < l.images_.size(); ++i) {
    for (const auto& q : FootprintOutline(l.cameras_[l.images_[i].camera],
                                          l.TrueWorldFromCamera(static_cast<int>(i)), plane, 32)) {
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
  }
  const double margin = 0.02 * std::min(footprint_u, footprint_v);
  plane.u_min = std::floor((lo.x() - margin) / gsd_m) * gsd_m;
  plane.v_min = std::floor((lo.y() - margin) / gsd_m) * gsd_m;
  plane.u_max = std::ceil((hi.x() + margin) / gsd_m) * gsd_m;
  plane.v_max = std::ceil((hi.y() + margin) / gsd_m) * gsd_m;
  l.plane_ = plane;
  Survey minimal;
  minimal.planes = {plane};
  minimal.output.gsd_mm = p.gsd_mm;
  l.canvas_ = CanvasGeometry::ForSurvey(minimal);
  return l;
}

Pose SynthLayout::TrueWorldFromCamera(int image) const {
  return instant_of(image).world_from_rig * cameras_[images_[image].camera].rig_from_camera;
}

int SynthLayout::DuplicateOfImage(int image) const {
  const int dup = instant_of(image).duplicate_of;
  return dup < 0 ? -1 : first_image_of_instant_[dup] + images_[image].camera;
}

Eigen::Matrix3d SynthLayout::TrueCanvasFromImage(int image) const {
  return CanvasFromImage(cameras_[images_[image].camera], instant_of(image).world_from_rig,
                         canvas_);
}

Survey SynthLayout::MakeSurvey(const SynthSurface& surface,
                               const std::filesystem::path& manifest) const {
  Survey s;
  s.name = "synth-" + params_.preset + "-seed" + std::to_string(params_.seed);
  s.manifest = manifest;
  s.cameras = cameras_;
  for (const SynthImage& im : images_) {
    const SynthInstant& in = instants_[im.instant];
    SurveyImage si;
    si.path = im.path;
    si.file = manifest.parent_path() / im.path;
    si.camera = im.camera;
    si.strip = in.strip;
    si.order = in.order;
    si.rough_pose = in.rough;
    s.images.push_back(si);
  }
  s.planes = {plane_};
  s.lines = surface.StructureLines();
  s.markers = surface.SurveyMarkers();
  s.output.gsd_mm = params_.gsd_mm;
  s.output.tile_size = 256;
  return s;
}

}  // namespace soffit
