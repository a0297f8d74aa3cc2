#include "engine/align/homography_aligner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <queue>
#include <thread>

#include <ceres/ceres.h>

#include "engine/align/cost_functions.h"
#include "engine/align/pair_weight.h"
#include "engine/check.h"
#include "engine/match/survey_image_cache.h"
#include "io/canvas.h"
#include "io/progress.h"

namespace soffit {
namespace {

constexpr int kLens = 4;  // the lens block's size (cost_functions.h)

struct Edge {
  int match = 0;
  int a = 0, b = 0;
  std::vector<Eigen::Vector2d> pa, pb;
};

Eigen::Matrix3d FromBlock(const double* h) {
  Eigen::Matrix3d m;
  m << h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0;
  return m;
}

void ToBlock(Eigen::Matrix3d m, double* h) {
  m /= m(2, 2);
  const double v[8] = {m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1)};
  std::copy(v, v + 8, h);
}

// A recorded pixel undistorted by a lens block (cost_functions.h's layout).
Eigen::Vector2d Undistorted(const double* lens, const RadialLensFrame& frame,
                            const Eigen::Vector2d& p) {
  double out[2];
  align_internal::UndistortRadial(lens, frame, p, out);
  return {out[0], out[1]};
}

// The step the spanning-tree chain takes along an edge: the rigid motion fitted to the edge's
// points, not the matcher's homography. A homography fitted to the overlap of two distorted
// photos carries the distortion as scale and perspective (on the demo survey, k1 = -0.08, each
// step along a strip scales by about 1.09), which compounds along the chain: 25 steps made
// frames 8 times too large and the global solve started 6,000 px from the truth and stopped
// at its iteration limit far from it. Frames of a strip nearly square-on to the plane keep
// their scale, so the rigid chain started 46 px off and the solve converged. The global solve
// frees scale and perspective anyway. Between images of two sizes, whose pixels need not be
// of one size on the surface, the step is the matcher's homography.
Eigen::Matrix3d ChainStep(const Edge& e, const Survey& survey, const Eigen::Matrix3d& homography) {
  const Camera& ca = survey.cameras[survey.images[e.a].camera];
  const Camera& cb = survey.cameras[survey.images[e.b].camera];
  if (ca.width != cb.width || ca.height != cb.height || e.pa.size() < 2) return homography;
  Eigen::Vector2d ma = Eigen::Vector2d::Zero(), mb = Eigen::Vector2d::Zero();
  for (size_t k = 0; k < e.pa.size(); ++k) ma += e.pa[k], mb += e.pb[k];
  ma /= static_cast<double>(e.pa.size());
  mb /= static_cast<double>(e.pb.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();  // sum of (a - ma)(b - mb)^T
  for (size_t k = 0; k < e.pa.size(); ++k) cov += (e.pa[k] - ma) * (e.pb[k] - mb).transpose();
  const double angle = std::atan2(cov(1, 0) - cov(0, 1), cov(0, 0) + cov(1, 1));
  Eigen::Matrix3d a_from_b = Eigen::Matrix3d::Identity();
  a_from_b.topLeftCorner<2, 2>() << std::cos(angle), -std::sin(angle), std::sin(angle),
      std::cos(angle);
  a_from_b.topRightCorner<2, 1>() = ma - a_from_b.topLeftCorner<2, 2>() * mb;
  return a_from_b;
}

}  // namespace

Result<Alignment> AlignWithoutPoses(const AlignInput& input, const AlignOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const Survey& survey = *input.survey;
  const SurveyMatches& matches = *input.matches;
  const int n = static_cast<int>(survey.images.size());

  std::vector<Edge> edges;
  std::vector<std::string> unusable(matches.matches.size());
  std::vector<char> admitted(matches.matches.size(), 0);
  for (size_t m = 0; m < matches.matches.size(); ++m) {
    const SurveyMatch& sm = matches.matches[m];
    if (!sm.match.ok) {
      unusable[m] = "not matched: " + sm.match.failure;
      continue;
    }
    if (static_cast<int>(sm.match.pairs.size()) < options.min_pair_points) {
      unusable[m] = "too few point pairs";
      continue;
    }
    Edge e{static_cast<int>(m), sm.pair.a, sm.pair.b, {}, {}};
    const size_t total = sm.match.pairs.size();
    const size_t keep = std::min<size_t>(total, options.max_points_per_pair);
    for (size_t k = 0; k < keep; ++k) {
      e.pa.push_back(sm.match.pairs[k * total / keep].point_in_a);
      e.pb.push_back(sm.match.pairs[k * total / keep].point_in_b);
    }
    edges.push_back(std::move(e));
  }

  // Reference: the first image of the reference strip (lowest order) that has a match.
  std::vector<std::vector<int>> adjacency(n);
  for (size_t e = 0; e < edges.size(); ++e) {
    adjacency[edges[e].a].push_back(static_cast<int>(e));
    adjacency[edges[e].b].push_back(static_cast<int>(e));
  }
  int reference = -1;
  const int ref_strip =
      options.reference_strip >= 0 ? options.reference_strip : survey.strip_ids().front();
  for (int i = 0; i < n; ++i) {
    const SurveyImage& im = survey.images[i];
    if (adjacency[i].empty() || im.strip != ref_strip) continue;
    if (reference < 0 || im.order < survey.images[reference].order) reference = i;
  }
  if (reference < 0) {
    for (int i = 0; i < n && reference < 0; ++i) {
      if (!adjacency[i].empty()) reference = i;
    }
  }
  if (reference < 0) {
    return Status::Invalid(survey.manifest.string() +
                           ": no image pair matched well enough to align anything");
  }

  // Chain along a maximum spanning tree (by inliers), from the reference.
  std::vector<double> h(static_cast<size_t>(n) * 8, 0.0);
  std::vector<char> placed(n, 0);
  std::vector<char> tree_edge(edges.size(), 0);
  ToBlock(Eigen::Matrix3d::Identity(), &h[reference * 8]);
  placed[reference] = 1;
  using Item = std::pair<int, int>;  // (inliers, edge)
  std::priority_queue<Item> queue;
  auto push_edges = [&](int image) {
    for (int e : adjacency[image]) {
      queue.push({matches.matches[edges[e].match].match.inliers, e});
    }
  };
  push_edges(reference);
  int placed_count = 1;
  while (!queue.empty()) {
    const int e = queue.top().second;
    queue.pop();
    const Edge& edge = edges[e];
    if (placed[edge.a] == placed[edge.b]) continue;
    const Eigen::Matrix3d a_from_b =
        ChainStep(edge, survey, matches.matches[edge.match].match.a_from_b);
    const int fresh = placed[edge.a] ? edge.b : edge.a;
    const Eigen::Matrix3d canvas_from_fresh =
        placed[edge.a] ? Eigen::Matrix3d(FromBlock(&h[edge.a * 8]) * a_from_b)
                       : Eigen::Matrix3d(FromBlock(&h[edge.b * 8]) * a_from_b.inverse());
    ToBlock(canvas_from_fresh, &h[fresh * 8]);
    placed[fresh] = 1;
    tree_edge[e] = 1;
    ++placed_count;
    push_edges(fresh);
  }

  // One radial lens per camera (cost_functions.h's lens block), about the camera's principal
  // point (the folder form's image centre), the radius normalised by the half diagonal,
  // starting from none. A camera with a calibrated lens is the matcher's business: it
  // undistorted the images before matching (engine/match/survey_matching.h), so its points
  // are undistorted already and its lens block stays at none.
  const int cameras = static_cast<int>(survey.cameras.size());
  std::vector<RadialLensFrame> lens_frame(cameras);
  std::vector<double> lens(static_cast<size_t>(cameras) * kLens, 0.0);
  std::vector<char> lens_free(cameras, 0);
  for (int c = 0; c < cameras; ++c) {
    const Camera& cam = survey.cameras[c];
    lens_frame[c].centre = Eigen::Vector2d(cam.cx, cam.cy);
    lens_frame[c].radius = 0.5 * std::hypot(cam.width, cam.height);
    lens_free[c] = !NeedsUndistortion(cam);
  }
  const auto camera_of = [&](int image) { return survey.images[image].camera; };
  const auto undistorted = [&](int image, const Eigen::Vector2d& p) {
    const int c = camera_of(image);
    return Undistorted(&lens[c * kLens], lens_frame[c], p);
  };
  const bool estimate_lens = options.global && options.lens_terms > 0 &&
                            std::find(lens_free.begin(), lens_free.end(), 1) != lens_free.end();
  std::vector<char> camera_used(cameras, 0);
  // Each camera's pixel shape about its centre (HomographyFramePriorCost): aspect, skew.
  std::vector<double> shape(static_cast<size_t>(cameras) * 2, 0.0);

  Alignment a;
  a.survey_name = survey.name;
  a.survey_manifest = survey.manifest.string();
  a.posed = false;
  a.levels = {"chain"};
  SolverSummary chain;
  chain.level = "chain";
  chain.problems = 1;
  chain.termination = "placed " + std::to_string(placed_count) + " images along a spanning tree";
  a.solver.push_back(chain);

  std::vector<char> dropped(edges.size(), 0);
  std::vector<std::string> drop_reason(edges.size());
  for (size_t e = 0; e < edges.size(); ++e) {
    const SurveyPair& sp = matches.matches[edges[e].match].pair;
    if (sp.kind != PairKind::kCross || tree_edge[e]) continue;
    if (!options.use_loop_closures ||
        matches.matches[edges[e].match].match.inlier_ratio < options.loop_closure_min_inlier_ratio) {
      dropped[e] = 1;
      drop_reason[e] = "cross-strip pair below the loop-closure inlier ratio";
    }
  }

  auto edge_fit = [&](size_t e, double* max_out, double* median_out) {
    const Edge& edge = edges[e];
    const Eigen::Matrix3d ha = FromBlock(&h[edge.a * 8]), hb = FromBlock(&h[edge.b * 8]);
    double sum = 0, mx = 0;
    std::vector<double> d;
    for (size_t k = 0; k < edge.pa.size(); ++k) {
      const double r = (ApplyHomography(ha, undistorted(edge.a, edge.pa[k])) -
                        ApplyHomography(hb, undistorted(edge.b, edge.pb[k])))
                           .norm();
      sum += r * r;
      mx = std::max(mx, r);
      d.push_back(r);
    }
    if (max_out) *max_out = mx;
    if (median_out) *median_out = Median(d);
    return std::sqrt(sum / std::max<size_t>(1, edge.pa.size()));
  };

  if (options.global) {
    a.levels.push_back("global");
    Progress progress("align: global", 1, "solve");
    SolverSummary total;
    total.level = "global";
    // Each pair's matches are weighted by how well the last solve fitted them (pair_weight.h),
    // so that a motion-blurred frame's smeared corners do not move its neighbours. Rounds go
    // on while a pair is dropped or a weight moves by more than kReweightChange, at most
    // max_drop_rounds.
    std::vector<double> weight(edges.size(), 1.0);
    for (int round = 0;; ++round) {
      ceres::Problem problem;
      for (int i = 0; i < n; ++i) {
        if (placed[i]) problem.AddParameterBlock(&h[i * 8], 8);
      }
      std::fill(camera_used.begin(), camera_used.end(), 0);
      int residuals = 0;
      for (size_t e = 0; e < edges.size(); ++e) {
        const Edge& edge = edges[e];
        if (dropped[e] || !placed[edge.a] || !placed[edge.b]) continue;
        for (size_t k = 0; k < edge.pa.size(); ++k) {
          ceres::LossFunction* loss =
              options.loss == RobustLoss::kHuber    ? static_cast<ceres::LossFunction*>(new ceres::HuberLoss(options.loss_scale_px))
              : options.loss == RobustLoss::kCauchy ? new ceres::CauchyLoss(options.loss_scale_px)
                                                    : nullptr;
          if (weight[e] != 1.0) {
            loss = new ceres::ScaledLoss(loss, weight[e], ceres::TAKE_OWNERSHIP);
          }
          const int ca = camera_of(edge.a), cb = camera_of(edge.b);
          if (ca == cb) {
            problem.AddResidualBlock(
                HomographyLensPointPairCost::Create(edge.pa[k], edge.pb[k], lens_frame[ca]), loss,
                &h[edge.a * 8], &h[edge.b * 8], &lens[ca * kLens]);
          } else {
            problem.AddResidualBlock(
                HomographyTwoLensPointPairCost::Create(edge.pa[k], edge.pb[k], lens_frame[ca],
                                                       lens_frame[cb]),
                loss, &h[edge.a * 8], &h[edge.b * 8], &lens[ca * kLens], &lens[cb * kLens]);
          }
          camera_used[ca] = camera_used[cb] = 1;
          ++residuals;
        }
      }
      // Every match term takes its cameras' lens blocks, held constant unless estimated; of
      // an estimated one, k2 and the centre only as the options say.
      const auto hold_lens_terms = [&](bool hold_centre) {
        for (int c = 0; c < cameras; ++c) {
          if (!camera_used[c]) continue;
          std::vector<int> held;
          if (options.lens_terms < 2) held.push_back(1);
          if (hold_centre || !options.lens_centre) {
            held.push_back(2);  // not insert({2, 3}): GCC 12 warns falsely of an overflow there
            held.push_back(3);
          }
          problem.SetManifold(&lens[c * kLens],
                              held.empty() ? nullptr : new ceres::SubsetManifold(kLens, held));
        }
      };
      for (int c = 0; c < cameras; ++c) {
        if (!camera_used[c]) continue;
        problem.SetParameterBlockConstant(&lens[c * kLens]);
        if (options.lens_centre) {
          problem.AddResidualBlock(
              LensCentrePriorCost::Create(options.lens_centre_sigma * lens_frame[c].radius),
              nullptr, &lens[c * kLens]);
        }
      }
      hold_lens_terms(false);
      // Each frame's prior leaves it what a nearly square-on pinhole gives (a similarity about
      // its centre, a little perspective); together they fix the projective freedom of the
      // canvas that no match observes. The reference frame's local map is the identity, which
      // sets the canvas's scale and rotation, and its corner's translation the canvas's place.
      for (int i = 0; i < n; ++i) {
        if (!placed[i]) continue;
        const Camera& c = survey.cameras[survey.images[i].camera];
        const Eigen::Vector2d centre(c.cx, c.cy);
        const double radius = 0.5 * std::hypot(c.width, c.height);
        problem.AddResidualBlock(
            HomographyFramePriorCost::Create(centre, radius, options.frame_shape_sigma,
                                             options.frame_perspective_sigma),
            nullptr, &h[i * 8], &shape[camera_of(i) * 2]);
        ++residuals;
        if (i == reference) {
          problem.AddResidualBlock(HomographyCentreScaleRotationCost::Create(centre, 1e-6),
                                   nullptr, &h[i * 8]);
          ++residuals;
        }
      }
      // The reference camera's pixels are the canvas's: its shape is none, which fixes the
      // stretch and shear of the whole canvas; every other camera's is estimated.
      problem.SetParameterBlockConstant(&shape[camera_of(reference) * 2]);
      problem.SetManifold(&h[reference * 8], new ceres::SubsetManifold(8, {2, 5}));
      ceres::Solver::Options so;
      so.max_num_iterations = options.max_iterations;
      so.num_threads = options.threads > 0 ? options.threads
                                            : std::max(1u, std::thread::hardware_concurrency());
      so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
      so.logging_type = ceres::SILENT;
      so.function_tolerance = 1e-10;
      so.parameter_tolerance = 1e-10;
      ceres::Solver::Summary summary;
      // The lens is freed in steps, each from where the last converged: from the
      // spanning-tree chain, whose pairwise homographies absorbed the distortion in
      // different ways, a free lens starts far from its basin, and with its centre free too
      // it wandered off (on the one-camera demo survey, the centre to 2,800 px off the frame
      // and k1 to +0.36). So: homographies alone, then with k1 and k2, then with the centre.
      const auto solve_step = [&]() {
        ceres::Solve(so, &problem, &summary);
        total.problems += 1;
        total.iterations += static_cast<int>(summary.iterations.size());
        if (total.problems == 1) total.initial_cost = summary.initial_cost;
      };
      if (estimate_lens) {
        if (round == 0) {
          hold_lens_terms(true);
          solve_step();
        }
        for (int c = 0; c < cameras; ++c) {
          if (camera_used[c] && lens_free[c]) problem.SetParameterBlockVariable(&lens[c * kLens]);
        }
        if (round == 0 && options.lens_centre) {
          solve_step();
          hold_lens_terms(false);
        }
      }
      ceres::Solve(so, &problem, &summary);
      total.problems += 1;
      total.parameter_blocks = placed_count;
      total.residuals = residuals;
      total.iterations += static_cast<int>(summary.iterations.size());
      if (total.problems == 1) total.initial_cost = summary.initial_cost;
      total.final_cost = summary.final_cost;
      total.termination = summary.message;
      if (round >= options.max_drop_rounds) break;
      std::vector<double> rms(edges.size(), 0), live;
      for (size_t e = 0; e < edges.size(); ++e) {
        if (dropped[e] || !placed[edges[e].a] || !placed[edges[e].b]) continue;
        rms[e] = edge_fit(e, nullptr, nullptr);
        live.push_back(rms[e]);
      }
      const double median = Median(live);  // the drop limit's and the weights'
      const double limit = std::max(options.drop_pair_rms_px, options.drop_pair_factor * median);
      // Worst first; a pair whose drop would cut the match graph stays, since an image (or a
      // strip) it alone connects would keep its place with nothing holding it there (on a
      // one-camera demo survey the one cross-strip pair left joined the strips, and dropping it
      // left one strip 330 px off).
      std::vector<int> candidates;
      for (size_t e = 0; e < edges.size(); ++e) {
        if (!dropped[e] && rms[e] > limit) candidates.push_back(static_cast<int>(e));
      }
      std::sort(candidates.begin(), candidates.end(),
                [&](int x, int y) { return rms[x] > rms[y]; });
      const auto components = [&]() {
        std::vector<int> parent(n);
        for (int i = 0; i < n; ++i) parent[i] = i;
        const auto find = [&](int i) {
          while (parent[i] != i) i = parent[i] = parent[parent[i]];
          return i;
        };
        int count = 0;
        for (int i = 0; i < n; ++i) count += placed[i];
        for (size_t e = 0; e < edges.size(); ++e) {
          if (dropped[e] || !placed[edges[e].a] || !placed[edges[e].b]) continue;
          const int ra = find(edges[e].a), rb = find(edges[e].b);
          if (ra != rb) parent[ra] = rb, --count;
        }
        return count;
      };
      int count = 0;
      const int connected = components();
      for (int e : candidates) {
        dropped[e] = 1;
        if (components() > connected) {
          dropped[e] = 0;
          continue;
        }
        drop_reason[e] = "residual " + std::to_string(rms[e]) + " px after the global solve";
        ++count;
      }
      if (count > 0) continue;
      double moved = 0;
      for (size_t e = 0; e < edges.size(); ++e) {
        if (dropped[e] || !placed[edges[e].a] || !placed[edges[e].b]) continue;
        const double w = PairWeight(rms[e], median);
        moved = std::max(moved, std::abs(w - weight[e]) / weight[e]);
        weight[e] = w;
      }
      if (moved <= kReweightChange) break;
    }
    total.seconds = progress.elapsed_seconds();
    progress.Advance();
    a.solver.push_back(total);
  }

  // Canvas: the placed footprints, shifted so the canvas starts at (0, 0).
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (int i = 0; i < n; ++i) {
    if (!placed[i]) continue;
    const Camera& c = survey.cameras[survey.images[i].camera];
    const Eigen::Matrix3d hi = FromBlock(&h[i * 8]);
    // With barrel distortion the undistorted frame reaches furthest at its corners.
    for (const Eigen::Vector2d& corner :
         {Eigen::Vector2d(0, 0), Eigen::Vector2d(c.width - 1, 0), Eigen::Vector2d(0, c.height - 1),
          Eigen::Vector2d(c.width - 1, c.height - 1)}) {
      const Eigen::Vector2d q = ApplyHomography(hi, undistorted(i, corner));
      x0 = std::min(x0, q.x()), x1 = std::max(x1, q.x());
      y0 = std::min(y0, q.y()), y1 = std::max(y1, q.y());
    }
  }
  Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
  shift(0, 2) = -std::floor(x0);
  shift(1, 2) = -std::floor(y0);
  a.canvas.gsd_m = survey.output.gsd_mm / 1000.0;
  a.canvas.width = static_cast<int64_t>(std::ceil(x1) - std::floor(x0)) + 1;
  a.canvas.height = static_cast<int64_t>(std::ceil(y1) - std::floor(y0)) + 1;
  a.canvas.plane.id = "nominal";
  a.canvas.plane.u_min = 0;
  a.canvas.plane.v_min = 0;
  a.canvas.plane.u_max = a.canvas.width * a.canvas.gsd_m;
  a.canvas.plane.v_max = a.canvas.height * a.canvas.gsd_m;

  for (int i = 0; i < n; ++i) {
    const SurveyImage& im = survey.images[i];
    AlignedImage ai;
    ai.index = i;
    ai.path = im.path;
    ai.camera = im.camera;
    ai.strip = im.strip;
    ai.order = im.order;
    ai.placed = placed[i];
    if (placed[i]) {
      Eigen::Matrix3d hi = shift * FromBlock(&h[i * 8]);
      ai.canvas_from_image = hi / hi(2, 2);
    } else {
      ai.reason = "no usable match connects it to the reference image";
      a.dropped.push_back({"image " + std::to_string(i) + " (" + im.path + ")", ai.reason});
    }
    a.images.push_back(std::move(ai));
  }
  for (int c = 0; c < cameras; ++c) {
    if (!lens_free[c]) continue;  // the survey's calibrated camera it is
    AlignedLens l;
    l.camera = c;
    l.focal_px = lens_frame[c].radius;
    l.cx = lens_frame[c].centre.x() + lens[c * kLens + 2];
    l.cy = lens_frame[c].centre.y() + lens[c * kLens + 3];
    l.k1 = lens[c * kLens];
    l.k2 = lens[c * kLens + 1];
    l.estimated = estimate_lens && camera_used[c];
    a.lenses.push_back(l);
  }
  std::vector<int> edge_of_match(matches.matches.size(), -1);
  for (size_t e = 0; e < edges.size(); ++e) edge_of_match[edges[e].match] = static_cast<int>(e);
  for (size_t m = 0; m < matches.matches.size(); ++m) {
    const SurveyMatch& sm = matches.matches[m];
    PairResidual r;
    r.a = sm.pair.a;
    r.b = sm.pair.b;
    r.kind = sm.pair.kind;
    r.matches = sm.match.inliers;
    r.inlier_ratio = sm.match.inlier_ratio;
    const int e = edge_of_match[m];
    if (e < 0) {
      r.dropped = unusable[m];
      a.dropped.push_back({"pair " + std::to_string(r.a) + "-" + std::to_string(r.b), r.dropped});
    } else if (!placed[edges[e].a] || !placed[edges[e].b]) {
      r.dropped = "an image of the pair is not placed";
    } else {
      r.rms_px = edge_fit(e, &r.max_px, &r.median_px);
      r.used = !dropped[e];
      r.dropped = drop_reason[e];
      if (r.used && r.kind == PairKind::kCross) ++a.loop_closures;
    }
    a.pairs.push_back(std::move(r));
  }
  SetReportedWeights(&a.pairs);
  a.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return a;
}

}  // namespace soffit
