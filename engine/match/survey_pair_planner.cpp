// PlanSurveyPairs (survey_matching.h): candidate pairs from the capture structure and, for
// posed surveys, from the rough footprints on the canvas.
#include "engine/match/survey_matching.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "io/canvas.h"

namespace soffit {
namespace {

// A convex polygon, counter-clockwise in (x, y) with the usual orientation formula (so
// clockwise on screen, where y points down; only consistency matters).
using Polygon = std::vector<Eigen::Vector2d>;

double Cross(const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

double Area(const Polygon& p) {
  double twice = 0;
  for (size_t i = 0, n = p.size(); i < n; ++i) {
    const Eigen::Vector2d& a = p[i];
    const Eigen::Vector2d& b = p[(i + 1) % n];
    twice += a.x() * b.y() - b.x() * a.y();
  }
  return 0.5 * twice;
}

// Andrew's monotone chain; drops collinear points.
Polygon ConvexHull(std::vector<Eigen::Vector2d> points) {
  std::sort(points.begin(), points.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  if (points.size() < 3) return points;
  Polygon hull(2 * points.size());
  size_t k = 0;
  for (const Eigen::Vector2d& p : points) {
    while (k >= 2 && Cross(hull[k - 2], hull[k - 1], p) <= 0) --k;
    hull[k++] = p;
  }
  for (size_t i = points.size() - 1, lower = k + 1; i-- > 0;) {
    while (k >= lower && Cross(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
    hull[k++] = points[i];
  }
  hull.resize(k - 1);
  return hull;
}

// Sutherland-Hodgman: the part of `subject` inside the convex `clip` (both counter-clockwise).
Polygon ClipConvex(const Polygon& subject, const Polygon& clip) {
  Polygon out = subject;
  for (size_t e = 0, n = clip.size(); e < n && !out.empty(); ++e) {
    const Eigen::Vector2d& p = clip[e];
    const Eigen::Vector2d& q = clip[(e + 1) % n];
    const Polygon in = std::move(out);
    out.clear();
    for (size_t i = 0, m = in.size(); i < m; ++i) {
      const Eigen::Vector2d& s = in[i];
      const Eigen::Vector2d& t = in[(i + 1) % m];
      const double ds = Cross(p, q, s), dt = Cross(p, q, t);
      if (ds >= 0) out.push_back(s);
      if ((ds >= 0) != (dt >= 0)) out.push_back(s + (t - s) * (ds / (ds - dt)));
    }
  }
  return out;
}

double IntersectionArea(const Polygon& a, const Polygon& b) {
  const Polygon c = ClipConvex(a, b);
  return c.size() < 3 ? 0.0 : std::max(0.0, Area(c));
}

struct Footprint {
  bool valid = false;
  Eigen::Matrix3d canvas_from_image = Eigen::Matrix3d::Identity();
  Polygon outline;          // the undistorted frame on the canvas, canvas pixels
  Polygon grown;            // outline + the uncertainty rectangle (Minkowski sum)
  double area = 0;          // of the outline
  Eigen::AlignedBox2d box;  // of `grown`
};

Footprint MakeFootprint(const Survey& survey, const SurveyImage& image,
                        const CanvasGeometry& canvas, double sigmas) {
  Footprint f;
  const Camera& camera = survey.cameras[image.camera];
  const PoseEstimate& rough = *image.rough_pose;
  if (camera.width <= 0 || camera.height <= 0 || camera.fx <= 0 || camera.fy <= 0) return f;
  const Pose world_from_camera = rough.world_from_rig * camera.rig_from_camera;
  const Plane& plane = canvas.plane;
  const Eigen::Vector3d n = plane.normal();
  const double distance = n.dot(plane.origin - world_from_camera.position);
  // Every corner ray must meet the plane in front of the camera; otherwise the homography
  // folds the frame through the horizon and its "footprint" means nothing.
  const Eigen::Matrix3d k_inv = camera.K().inverse();
  const double w = camera.width - 1, h = camera.height - 1;
  for (const Eigen::Vector2d& corner : {Eigen::Vector2d(0, 0), Eigen::Vector2d(w, 0),
                                        Eigen::Vector2d(w, h), Eigen::Vector2d(0, h)}) {
    const Eigen::Vector3d ray = world_from_camera.rotation * (k_inv * corner.homogeneous());
    const double denom = n.dot(ray);
    if (std::abs(denom) < 1e-12 || distance / denom <= 0) return f;
  }
  f.canvas_from_image = CanvasFromImage(camera, rough.world_from_rig, canvas);
  for (const Eigen::Vector2d& corner : {Eigen::Vector2d(0, 0), Eigen::Vector2d(w, 0),
                                        Eigen::Vector2d(w, h), Eigen::Vector2d(0, h)}) {
    f.outline.push_back(ApplyHomography(f.canvas_from_image, corner));
  }
  f.outline = ConvexHull(f.outline);
  f.area = f.outline.size() >= 3 ? Area(f.outline) : 0.0;
  if (!(f.area > 0) || !std::isfinite(f.area)) return f;

  // The uncertainty, per canvas axis, in metres. Position sigmas are given along the world
  // axes; a shift parallel to the plane moves the footprint by as much, one along the normal
  // scales it about the centre. A tilt (roll, pitch) of sigma moves it by about distance x
  // sigma (more when oblique: "roughly"), a yaw turns its corners by half-diagonal x sigma.
  Eigen::AlignedBox2d outline_box;
  for (const Eigen::Vector2d& p : f.outline) outline_box.extend(p);
  const Eigen::Vector2d half_m = 0.5 * outline_box.sizes() * canvas.gsd_m;
  const Eigen::Vector3d s = rough.sigma_position_m;
  auto along = [&](const Eigen::Vector3d& axis) {
    return std::sqrt((axis.cwiseProduct(s)).squaredNorm());
  };
  const double sigma_u = along(plane.u_axis), sigma_v = along(plane.v_axis);
  const double sigma_n = along(n);
  const double att = DegToRad(rough.sigma_rpy_deg.maxCoeff());
  const double d = std::abs(distance);
  const double tilt = d * att, yaw = half_m.norm() * att;
  const double grow_u = sigmas * std::sqrt(sigma_u * sigma_u + tilt * tilt + yaw * yaw +
                                           std::pow(half_m.x() * sigma_n / d, 2));
  const double grow_v = sigmas * std::sqrt(sigma_v * sigma_v + tilt * tilt + yaw * yaw +
                                           std::pow(half_m.y() * sigma_n / d, 2));
  const Eigen::Vector2d grow_px(grow_u / canvas.gsd_m, grow_v / canvas.gsd_m);
  std::vector<Eigen::Vector2d> sum;
  for (const Eigen::Vector2d& p : f.outline) {
    for (const Eigen::Vector2d& sign : {Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, -1),
                                        Eigen::Vector2d(1, 1), Eigen::Vector2d(-1, 1)}) {
      sum.push_back(p + sign.cwiseProduct(grow_px));
    }
  }
  f.grown = ConvexHull(std::move(sum));
  for (const Eigen::Vector2d& p : f.grown) f.box.extend(p);
  f.valid = f.box.sizes().allFinite();
  return f;
}

// Rank of each image's order among the distinct orders of its strip: "the next N instants"
// counts instants that exist.
std::vector<int> InstantRanks(const Survey& survey) {
  std::map<int, std::vector<int>> orders;  // strip -> sorted distinct orders
  for (const SurveyImage& im : survey.images) orders[im.strip].push_back(im.order);
  for (auto& [strip, list] : orders) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  std::vector<int> rank(survey.images.size());
  for (size_t i = 0; i < survey.images.size(); ++i) {
    const std::vector<int>& list = orders[survey.images[i].strip];
    rank[i] = static_cast<int>(std::lower_bound(list.begin(), list.end(), survey.images[i].order) -
                               list.begin());
  }
  return rank;
}

// The kind a posed pair would have, or nothing when the capture structure rules it out.
std::optional<PairKind> KindOf(const SurveyImage& a, const SurveyImage& b, int rank_a, int rank_b,
                               const PairPlanOptions& o) {
  if (a.strip == b.strip) {
    const int steps = std::abs(rank_a - rank_b);
    if (steps == 0) {
      if (o.rig && a.camera != b.camera) return PairKind::kRig;
      return std::nullopt;
    }
    if (steps <= o.along_neighbours) return PairKind::kAlong;
    return std::nullopt;
  }
  if (o.cross && std::abs(a.strip - b.strip) == 1) return PairKind::kCross;
  return std::nullopt;
}

SurveyPair MakePair(int i, int j, PairKind kind) {
  SurveyPair p;
  p.a = std::min(i, j);
  p.b = std::max(i, j);
  p.kind = kind;
  return p;
}

std::vector<SurveyPair> PlanPosed(const Survey& survey, const PairPlanOptions& o) {
  const CanvasGeometry canvas = CanvasGeometry::ForSurvey(survey);
  const int n = static_cast<int>(survey.images.size());
  std::vector<Footprint> fp(n);
  for (int i = 0; i < n; ++i) {
    fp[i] = MakeFootprint(survey, survey.images[i], canvas, o.footprint_sigmas);
  }
  std::vector<double> sizes;
  for (const Footprint& f : fp) {
    if (f.valid) sizes.push_back(f.box.sizes().maxCoeff());
  }
  if (sizes.empty()) return {};
  std::nth_element(sizes.begin(), sizes.begin() + sizes.size() / 2, sizes.end());
  const double cell = std::max(1.0, sizes[sizes.size() / 2]);
  // A footprint this much larger than the median is a grazing view; its cells would flood the
  // grid and its pairs could not be matched anyway.
  constexpr double kMaxSizeRatio = 64;
  for (Footprint& f : fp) {
    if (f.valid && f.box.sizes().maxCoeff() > kMaxSizeRatio * cell) f.valid = false;
  }

  auto cell_of = [&](double v) { return static_cast<int64_t>(std::floor(v / cell)); };
  auto key_of = [](int64_t cx, int64_t cy) {
    return (static_cast<uint64_t>(cx) << 32) ^ static_cast<uint32_t>(cy);
  };
  std::unordered_map<uint64_t, std::vector<int>> grid;
  grid.reserve(4 * sizes.size());
  for (int i = 0; i < n; ++i) {
    if (!fp[i].valid) continue;
    const Eigen::AlignedBox2d& b = fp[i].box;
    for (int64_t cy = cell_of(b.min().y()); cy <= cell_of(b.max().y()); ++cy) {
      for (int64_t cx = cell_of(b.min().x()); cx <= cell_of(b.max().x()); ++cx) {
        grid[key_of(cx, cy)].push_back(i);
      }
    }
  }

  const std::vector<int> rank = InstantRanks(survey);
  std::vector<SurveyPair> pairs;
  for (const auto& [key, members] : grid) {
    for (size_t x = 0; x < members.size(); ++x) {
      for (size_t y = x + 1; y < members.size(); ++y) {
        const int i = std::min(members[x], members[y]), j = std::max(members[x], members[y]);
        const Eigen::AlignedBox2d& bi = fp[i].box;
        const Eigen::AlignedBox2d& bj = fp[j].box;
        if (!bi.intersects(bj)) continue;
        // Two boxes share several cells; the pair is judged only in the cell holding the
        // corner of their intersection, so it is found once.
        const Eigen::Vector2d corner = bi.intersection(bj).min();
        if (key_of(cell_of(corner.x()), cell_of(corner.y())) != key) continue;
        const std::optional<PairKind> kind =
            KindOf(survey.images[i], survey.images[j], rank[i], rank[j], o);
        if (!kind) continue;
        const double smaller = std::min(fp[i].area, fp[j].area);
        const double grown = IntersectionArea(fp[i].grown, fp[j].grown) / smaller;
        if (grown < o.min_overlap) continue;
        SurveyPair p = MakePair(i, j, *kind);
        Eigen::Matrix3d h = fp[i].canvas_from_image.inverse() * fp[j].canvas_from_image;
        p.predicted_a_from_b = h / h(2, 2);
        p.predicted_overlap =
            std::min(1.0, IntersectionArea(fp[i].outline, fp[j].outline) / smaller);
        pairs.push_back(std::move(p));
      }
    }
  }
  return pairs;
}

std::vector<SurveyPair> PlanUnposed(const Survey& survey, const PairPlanOptions& o) {
  const std::vector<int> rank = InstantRanks(survey);
  // strip -> instants (by rank) -> images
  std::map<int, std::vector<std::vector<int>>> strips;
  for (size_t i = 0; i < survey.images.size(); ++i) {
    auto& instants = strips[survey.images[i].strip];
    if (static_cast<int>(instants.size()) <= rank[i]) instants.resize(rank[i] + 1);
    instants[rank[i]].push_back(static_cast<int>(i));
  }
  std::vector<SurveyPair> pairs;
  for (const auto& [strip, instants] : strips) {
    for (size_t k = 0; k < instants.size(); ++k) {
      for (int i : instants[k]) {
        if (o.rig) {
          for (int j : instants[k]) {
            if (i < j && survey.images[i].camera != survey.images[j].camera) {
              pairs.push_back(MakePair(i, j, PairKind::kRig));
            }
          }
        }
        for (size_t step = 1;
             step <= static_cast<size_t>(o.along_neighbours) && k + step < instants.size();
             ++step) {
          for (int j : instants[k + step]) {
            // Without footprints the other cameras are paired at the next instant only: the
            // rig's side overlap times the along overlap is all they share, less further on.
            const bool same_camera = survey.images[i].camera == survey.images[j].camera;
            if (same_camera || step == 1) pairs.push_back(MakePair(i, j, PairKind::kAlong));
          }
        }
      }
    }
  }
  return pairs;
}

}  // namespace

Status PairPlanOptions::Check() const {
  if (along_neighbours < 0) {
    return Status::Invalid("PairPlanOptions.along_neighbours: must be >= 0, got " +
                           std::to_string(along_neighbours));
  }
  if (!(footprint_sigmas >= 0) || !std::isfinite(footprint_sigmas)) {
    return Status::Invalid("PairPlanOptions.footprint_sigmas: must be finite and >= 0, got " +
                           std::to_string(footprint_sigmas));
  }
  if (!(min_overlap >= 0 && min_overlap <= 1)) {
    return Status::Invalid("PairPlanOptions.min_overlap: must be in [0, 1], got " +
                           std::to_string(min_overlap));
  }
  return Status::Ok();
}

std::vector<SurveyPair> PlanSurveyPairs(const Survey& survey, const PairPlanOptions& options) {
  const Status s = options.Check();
  if (!s.ok()) throw StatusError(s);
  for (size_t i = 0; i < survey.images.size(); ++i) {
    const int c = survey.images[i].camera;
    if (c < 0 || c >= static_cast<int>(survey.cameras.size())) {
      throw StatusError(Status::Invalid(survey.images[i].path + ": camera index " +
                                        std::to_string(c) + " is not in the survey"));
    }
  }
  std::vector<SurveyPair> pairs =
      survey.has_poses() ? PlanPosed(survey, options) : PlanUnposed(survey, options);
  std::sort(pairs.begin(), pairs.end(), [](const SurveyPair& x, const SurveyPair& y) {
    return std::pair(x.a, x.b) < std::pair(y.a, y.b);
  });
  return pairs;
}

}  // namespace soffit
