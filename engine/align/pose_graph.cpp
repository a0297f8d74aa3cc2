#include "engine/align/pose_graph.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <sstream>

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "engine/align/pair_weight.h"
#include "engine/check.h"

namespace soffit {

PlaneFrame PlaneFrame::Of(const Plane& plane, double u_min, double v_min, double gsd_m) {
  PlaneFrame f;
  f.u_axis = plane.u_axis.normalized();
  f.v_axis = plane.v_axis.normalized();
  f.normal = f.u_axis.cross(f.v_axis).normalized();
  f.origin = plane.PointAt(u_min, v_min);
  f.gsd_m = gsd_m;
  return f;
}

Pose RigState::world_from_rig() const {
  double m[9];
  ceres::AngleAxisToRotationMatrix(pose, m);  // column-major
  Eigen::Matrix3d exp_w;
  for (int c = 0; c < 3; ++c) {
    for (int r = 0; r < 3; ++r) exp_w(r, c) = m[c * 3 + r];
  }
  return Pose{exp_w * r0, Eigen::Vector3d(pose[3], pose[4], pose[5])};
}

void RigState::Fold() {
  r0 = world_from_rig().rotation;
  pose[0] = pose[1] = pose[2] = 0;
}

RigState RigState::From(const Pose& world_from_rig) {
  RigState s;
  s.r0 = world_from_rig.rotation;
  s.pose[3] = world_from_rig.position.x();
  s.pose[4] = world_from_rig.position.y();
  s.pose[5] = world_from_rig.position.z();
  return s;
}

namespace {

Eigen::Vector3d RayOf(const Camera& camera, const Eigen::Vector2d& undistorted_pixel) {
  return {(undistorted_pixel.x() - camera.cx) / camera.fx,
          (undistorted_pixel.y() - camera.cy) / camera.fy, 1.0};
}

// The constant vectors of cost_functions.h for one ray under an instant's r0.
void RigVectors(const RigState& s, const Camera& camera, const Eigen::Vector3d& ray,
                Eigen::Vector3d* d0, Eigen::Vector3d* c0) {
  *d0 = s.r0 * (camera.rig_from_camera.rotation * ray);
  *c0 = s.r0 * camera.rig_from_camera.position;
}

}  // namespace

PoseGraph::PoseGraph(const Survey& survey, const SurveyMatches& matches,
                     const AlignOptions& options, const std::vector<LineSamples>& lines,
                     const std::vector<MarkerObservation>& markers)
    : survey_(&survey), options_(options) {
  SOFFIT_CHECK(!survey.planes.empty(), "a posed survey needs a plane");
  const Plane& p = survey.planes.front();
  plane_ = PlaneFrame::Of(p, p.u_min, p.v_min, survey.output.gsd_mm / 1000.0);

  std::map<std::pair<int, int>, int> instant_of_key;
  instant_of_image_.assign(survey.images.size(), -1);
  for (size_t i = 0; i < survey.images.size(); ++i) {
    const SurveyImage& im = survey.images[i];
    SOFFIT_CHECK(im.rough_pose.has_value(), "image " << i << " has no rough pose");
    auto [it, fresh] =
        instant_of_key.emplace(std::make_pair(im.strip, im.order), static_cast<int>(instants_.size()));
    if (fresh) {
      InstantInfo info;
      info.strip = im.strip;
      info.order = im.order;
      info.rough = *im.rough_pose;
      instants_.push_back(info);
    }
    instants_[it->second].images.push_back(static_cast<int>(i));
    instant_of_image_[i] = it->second;
  }

  for (size_t m = 0; m < matches.matches.size(); ++m) {
    const SurveyMatch& sm = matches.matches[m];
    PairObservations po;
    po.match = static_cast<int>(m);
    po.a = sm.pair.a;
    po.b = sm.pair.b;
    SOFFIT_CHECK(po.a >= 0 && po.b >= 0 && po.a < static_cast<int>(survey.images.size()) &&
                     po.b < static_cast<int>(survey.images.size()),
                 "match " << m << " names an image outside the survey");
    po.instant_a = instant_of_image_[po.a];
    po.instant_b = instant_of_image_[po.b];
    po.kind = sm.pair.kind;
    po.inlier_ratio = sm.match.inlier_ratio;
    po.matched_points = sm.match.inliers;
    if (!sm.match.ok) {
      po.unusable = "not matched: " + sm.match.failure;
    } else if (static_cast<int>(sm.match.pairs.size()) < options.min_pair_points) {
      po.unusable = "too few point pairs (" + std::to_string(sm.match.pairs.size()) + ")";
    } else {
      po.usable = true;
      const Camera& ca = survey.cameras[survey.images[po.a].camera];
      const Camera& cb = survey.cameras[survey.images[po.b].camera];
      const size_t n = sm.match.pairs.size();
      const size_t keep = std::min<size_t>(n, options.max_points_per_pair);
      for (size_t k = 0; k < keep; ++k) {
        const PointPair& pp = sm.match.pairs[k * n / keep];
        po.rays_a.push_back(RayOf(ca, pp.point_in_a));
        po.rays_b.push_back(RayOf(cb, pp.point_in_b));
      }
    }
    pairs_.push_back(std::move(po));
  }

  for (const LineSamples& ls : lines) {
    SOFFIT_CHECK(ls.image >= 0 && ls.image < static_cast<int>(survey.images.size()) &&
                     ls.line >= 0 && ls.line < static_cast<int>(survey.lines.size()),
                 "line samples name an image or line outside the survey");
    LineRays lr{ls.image, ls.line, {}};
    const Camera& c = survey.cameras[survey.images[ls.image].camera];
    for (const Eigen::Vector2d& s : ls.samples) lr.rays.push_back(RayOf(c, s));
    lines_.push_back(std::move(lr));
  }
  for (const MarkerObservation& mo : markers) {
    SOFFIT_CHECK(mo.image >= 0 && mo.image < static_cast<int>(survey.images.size()) &&
                     mo.marker >= 0 && mo.marker < static_cast<int>(survey.markers.size()),
                 "a marker observation names an image or marker outside the survey");
    const Camera& c = survey.cameras[survey.images[mo.image].camera];
    markers_.push_back({mo.image, mo.marker, RayOf(c, mo.centre)});
  }
}

std::vector<RigState> PoseGraph::RoughState() const {
  std::vector<RigState> state;
  state.reserve(instants_.size());
  for (const InstantInfo& i : instants_) state.push_back(RigState::From(i.rough.world_from_rig));
  return state;
}

Eigen::Vector2d PoseGraph::CanvasPoint(const std::vector<RigState>& state, int image,
                                       const Eigen::Vector3d& ray) const {
  const RigState& s = state[instant_of_image_[image]];
  Eigen::Vector3d d0, c0;
  RigVectors(s, survey_->cameras[survey_->images[image].camera], ray, &d0, &c0);
  double p[2];
  align_internal::ObservationToCanvas(plane_, s.pose, d0, c0, p);
  return {p[0], p[1]};
}

std::vector<Eigen::Vector3d> PoseGraph::GridRays(int image) const {
  const Camera& c = survey_->cameras[survey_->images[image].camera];
  std::vector<Eigen::Vector3d> rays;
  for (int gy = 0; gy < 3; ++gy) {
    for (int gx = 0; gx < 3; ++gx) {
      const Eigen::Vector2d px((c.width - 1) * (0.1 + 0.4 * gx), (c.height - 1) * (0.1 + 0.4 * gy));
      rays.push_back(RayOf(c, c.UndistortPixel(px)));
    }
  }
  return rays;
}

PairFit PoseGraph::FitOf(const std::vector<RigState>& state, int pair) const {
  const PairObservations& po = pairs_[pair];
  PairFit fit;
  if (po.rays_a.empty()) return fit;
  std::vector<double> d;
  d.reserve(po.rays_a.size());
  double sum = 0;
  for (size_t k = 0; k < po.rays_a.size(); ++k) {
    const double e = (CanvasPoint(state, po.a, po.rays_a[k]) -
                      CanvasPoint(state, po.b, po.rays_b[k])).norm();
    d.push_back(e);
    sum += e * e;
    fit.max_px = std::max(fit.max_px, e);
  }
  fit.rms_px = std::sqrt(sum / d.size());
  fit.median_px = Median(std::move(d));
  return fit;
}

void PoseGraph::ApplyPlaneMotion(const Rigid2d& motion, RigState* state) const {
  // The motion in world terms: rotate about the plane normal through the canvas origin, then
  // shift within the plane. basis = [u v n].
  Eigen::Matrix3d basis;
  basis << plane_.u_axis, plane_.v_axis, plane_.normal;
  Eigen::Matrix3d in_plane = Eigen::Matrix3d::Identity();
  in_plane.topLeftCorner<2, 2>() = motion.rotation;
  const Eigen::Matrix3d a = basis * in_plane * basis.transpose();
  const Eigen::Vector3d shift =
      plane_.gsd_m * (motion.translation.x() * plane_.u_axis + motion.translation.y() * plane_.v_axis);
  const Pose p = state->world_from_rig();
  const Pose moved{a * p.rotation, a * (p.position - plane_.origin) + plane_.origin + shift};
  *state = RigState::From(moved);
}

SolverSummary PoseGraph::SolveOnce(const SolveSpec& spec, std::vector<RigState>* state,
                                   bool robust) const {
  const auto start = std::chrono::steady_clock::now();
  std::vector<char> in_problem(instants_.size(), 0);
  for (int i : spec.instants) in_problem[i] = 1;

  // One loss object per kind of term, shared by all its residuals (the problem does not own
  // them): a loss per residual was a tenth of the memory of a half-million-residual problem.
  // They are declared before the problem, so they outlive it.
  std::vector<std::unique_ptr<ceres::LossFunction>> losses;
  auto make_loss = [&](double scale) -> ceres::LossFunction* {
    if (!robust) return nullptr;
    switch (options_.loss) {
      case RobustLoss::kHuber: losses.push_back(std::make_unique<ceres::HuberLoss>(scale)); break;
      case RobustLoss::kCauchy: losses.push_back(std::make_unique<ceres::CauchyLoss>(scale)); break;
      case RobustLoss::kNone: return nullptr;
    }
    return losses.back().get();
  };
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::LossFunction* const point_loss = make_loss(options_.loss_scale_px);
  const auto& cameras = survey_->cameras;
  const auto& images = survey_->images;

  for (int i : spec.instants) problem.AddParameterBlock((*state)[i].pose, 6);

  int residual_count = 0;
  for (size_t p = 0; p < pairs_.size(); ++p) {
    const PairObservations& po = pairs_[p];
    if (!po.usable || !in_problem[po.instant_a] || !in_problem[po.instant_b]) continue;
    if (!spec.pair_allowed.empty() && !spec.pair_allowed[p]) continue;
    RigState& sa = (*state)[po.instant_a];
    RigState& sb = (*state)[po.instant_b];
    const Camera& ca = cameras[images[po.a].camera];
    const Camera& cb = cameras[images[po.b].camera];
    ceres::LossFunction* pair_loss = point_loss;
    if (!spec.pair_weight.empty() && spec.pair_weight[p] != 1.0) {
      // ScaledLoss of no loss is a plain weight, as wanted for the plain first solve.
      losses.push_back(std::make_unique<ceres::ScaledLoss>(point_loss, spec.pair_weight[p],
                                                           ceres::DO_NOT_TAKE_OWNERSHIP));
      pair_loss = losses.back().get();
    }
    for (size_t k = 0; k < po.rays_a.size(); ++k) {
      Eigen::Vector3d d0a, c0a, d0b, c0b;
      RigVectors(sa, ca, po.rays_a[k], &d0a, &c0a);
      RigVectors(sb, cb, po.rays_b[k], &d0b, &c0b);
      if (po.instant_a == po.instant_b) {
        problem.AddResidualBlock(RigPointPairCost::Create(plane_, d0a, c0a, d0b, c0b),
                                 pair_loss, sa.pose);
      } else {
        problem.AddResidualBlock(PointPairCost::Create(plane_, d0a, c0a, d0b, c0b), pair_loss,
                                 sa.pose, sb.pose);
      }
      ++residual_count;
    }
  }
  if (spec.lines) {
    const double w = 1.0 / (options_.line_sigma_px * options_.line_sigma_px);
    losses.push_back(std::make_unique<ceres::ScaledLoss>(make_loss(options_.line_sigma_px), w,
                                                         ceres::DO_NOT_TAKE_OWNERSHIP));
    ceres::LossFunction* const line_loss = losses.back().get();
    for (const LineRays& lr : lines_) {
      const int inst = instant_of_image_[lr.image];
      if (!in_problem[inst]) continue;
      const StructureLine& line = survey_->lines[lr.line];
      const Eigen::Vector3d dir = (line.to - line.from).normalized();
      for (const Eigen::Vector3d& ray : lr.rays) {
        Eigen::Vector3d d0, c0;
        RigVectors((*state)[inst], cameras[images[lr.image].camera], ray, &d0, &c0);
        problem.AddResidualBlock(LineSampleCost::Create(plane_, d0, c0, line.from, dir),
                                 line_loss, (*state)[inst].pose);
        ++residual_count;
      }
    }
  }
  if (spec.markers) {
    ceres::LossFunction* const marker_loss = make_loss(1.0);
    for (const MarkerRay& mr : markers_) {
      const int inst = instant_of_image_[mr.image];
      if (!in_problem[inst]) continue;
      Eigen::Vector3d d0, c0;
      RigVectors((*state)[inst], cameras[images[mr.image].camera], mr.ray, &d0, &c0);
      problem.AddResidualBlock(
          MarkerCost::Create(plane_, d0, c0, survey_->markers[mr.marker].position,
                             options_.marker_sigma_px),
          marker_loss, (*state)[inst].pose);
      ++residual_count;
    }
  }
  if (spec.priors) {
    for (int i : spec.instants) {
      const PoseEstimate& rough = instants_[i].rough;
      const Eigen::Vector3d sigma_rot = rough.sigma_rpy_deg * (kPi / 180.0);
      problem.AddResidualBlock(
          PosePriorCost::Create((*state)[i].r0 * rough.world_from_rig.rotation.transpose(),
                                rough.world_from_rig.position, sigma_rot.cwiseMax(1e-9),
                                rough.sigma_position_m.cwiseMax(1e-9)),
          nullptr, (*state)[i].pose);
      ++residual_count;
    }
  }

  ceres::Solver::Options so;
  so.max_num_iterations = options_.max_iterations;
  so.num_threads = std::max(1, spec.threads);
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.function_tolerance = 1e-10;
  so.gradient_tolerance = 1e-12;
  so.parameter_tolerance = 1e-10;
  if (spec.sparse &&
      ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) {
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    so.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  } else if (spec.sparse &&
             ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE)) {
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    so.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  } else {
    so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  }
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  for (int i : spec.instants) (*state)[i].Fold();

  SolverSummary s;
  s.level = spec.level;
  s.problems = 1;
  s.parameter_blocks = static_cast<int>(spec.instants.size());
  s.residuals = residual_count;
  s.iterations = static_cast<int>(summary.iterations.size());
  s.initial_cost = summary.initial_cost;
  s.final_cost = summary.final_cost;
  s.termination = summary.message;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return s;
}

SolverSummary PoseGraph::Solve(const SolveSpec& spec, std::vector<RigState>* state,
                               std::vector<DroppedPair>* dropped) const {
  SolverSummary total;
  SolveSpec local = spec;
  if (local.pair_allowed.empty()) local.pair_allowed.assign(pairs_.size(), 1);
  std::vector<char> in_problem(instants_.size(), 0);
  for (int i : spec.instants) in_problem[i] = 1;
  // From rough poses (decimetres, hundreds of pixels off) a robust loss converges slowly and
  // a pair judged before convergence would be dropped for the solver's slowness, so the
  // first solve is plain least squares: nearly linear in the positions, it lands close in a
  // few iterations. The robust solves and the drops start from there.
  const SolverSummary plain = SolveOnce(local, state, /*robust=*/false);
  for (int round = 0;; ++round) {
    const SolverSummary s = SolveOnce(local, state, /*robust=*/true);
    if (round == 0) {
      total = s;
      total.initial_cost = plain.initial_cost;
      total.iterations += plain.iterations;
      total.seconds += plain.seconds;
    } else {
      total.iterations += s.iterations;
      total.final_cost = s.final_cost;
      total.seconds += s.seconds;
      total.termination = s.termination;
      total.residuals = s.residuals;
    }
    if (round >= options_.max_drop_rounds) break;
    std::vector<std::pair<int, double>> fits;
    for (size_t p = 0; p < pairs_.size(); ++p) {
      const PairObservations& po = pairs_[p];
      if (!po.usable || !local.pair_allowed[p]) continue;
      if (!in_problem[po.instant_a] || !in_problem[po.instant_b]) continue;
      fits.emplace_back(static_cast<int>(p), FitOf(*state, static_cast<int>(p)).rms_px);
    }
    std::vector<double> rms;
    for (const auto& f : fits) rms.push_back(f.second);
    const double median = Median(rms);  // the drop threshold's and the weights'
    const double threshold =
        std::max(options_.drop_pair_rms_px, options_.drop_pair_factor * median);
    int count = 0;
    for (const auto& [p, r] : fits) {
      if (r <= threshold) continue;
      std::ostringstream why;
      why.precision(3);
      why << "residual " << r << " px after the " << spec.level << " solve (limit " << threshold
          << " px)";
      local.pair_allowed[p] = 0;
      dropped->push_back({p, why.str()});
      ++count;
    }
    if (count > 0) continue;
    if (local.pair_weight.empty()) local.pair_weight.assign(pairs_.size(), 1.0);
    double moved = 0;
    for (const auto& [p, r] : fits) {
      const double w = PairWeight(r, median);
      moved = std::max(moved, std::abs(w - local.pair_weight[p]) / local.pair_weight[p]);
      local.pair_weight[p] = w;
    }
    if (moved <= kReweightChange) break;
  }
  return total;
}

void PoseGraph::MarkDropped(const std::vector<DroppedPair>& dropped) {
  for (const DroppedPair& d : dropped) {
    if (!pairs_[d.pair].usable) continue;
    pairs_[d.pair].usable = false;
    pairs_[d.pair].unusable = d.reason;
  }
}

}  // namespace soffit
