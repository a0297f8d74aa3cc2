#include "engine/align/survey_aligner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <set>
#include <string>
#include <thread>

#include <tbb/parallel_for.h>

#include "engine/align/homography_aligner.h"
#include "engine/align/pair_weight.h"
#include "engine/align/pose_graph.h"
#include "engine/check.h"
#include "io/canvas.h"
#include "io/progress.h"

namespace soffit {
namespace {

// Union-find over instants.
class Components {
 public:
  explicit Components(int n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  int Find(int i) {
    while (parent_[i] != i) i = parent_[i] = parent_[parent_[i]];
    return i;
  }
  void Join(int a, int b) { parent_[Find(a)] = Find(b); }

 private:
  std::vector<int> parent_;
};

void Accumulate(const SolverSummary& s, SolverSummary* total) {
  total->problems += s.problems;
  total->parameter_blocks += s.parameter_blocks;
  total->residuals += s.residuals;
  total->iterations += s.iterations;
  total->initial_cost += s.initial_cost;
  total->final_cost += s.final_cost;
  total->seconds += s.seconds;
  if (!s.termination.empty()) total->termination = s.termination;
}

struct Group {
  int strip = 0;
  std::vector<int> instants;  // by order; instants[0] is shared with the previous group
};

std::string ImageName(const Survey& survey, int image) {
  return "image " + std::to_string(image) + " (" + survey.images[image].path + ")";
}

class HierarchicalSolve {
 public:
  HierarchicalSolve(const AlignInput& input, const AlignOptions& options)
      : survey_(*input.survey),
        options_(options),
        graph_(*input.survey, *input.matches, options, input.lines, input.markers),
        threads_(options.threads > 0 ? options.threads
                                     : std::max(1u, std::thread::hardware_concurrency())) {}

  Result<Alignment> Run() {
    const auto start = std::chrono::steady_clock::now();
    FindMainComponent();
    if (placed_count_ == 0) {
      return Status::Invalid(survey_.manifest.string() +
                             ": no image pair matched well enough to align anything");
    }
    state_ = graph_.RoughState();
    if (options_.group) GroupAndStrip();
    if (options_.plane) AlignStripsOnPlane();
    if (options_.global) Global();
    Alignment a = Output();
    a.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return a;
  }

 private:
  // Instants joined by usable pairs; the largest component is aligned, the rest reported.
  void FindMainComponent() {
    const int n = static_cast<int>(graph_.instants().size());
    Components comp(n);
    std::vector<char> touched(n, 0);
    for (const PairObservations& p : graph_.pairs()) {
      if (!p.usable) continue;
      comp.Join(p.instant_a, p.instant_b);
      touched[p.instant_a] = touched[p.instant_b] = 1;
    }
    std::map<int, int> size;
    for (int i = 0; i < n; ++i) {
      if (touched[i]) ++size[comp.Find(i)];
    }
    int best = -1, best_size = 0;
    for (const auto& [root, count] : size) {
      if (count > best_size) best = root, best_size = count;
    }
    placed_.assign(n, 0);
    why_not_.assign(n, "");
    for (int i = 0; i < n; ++i) {
      if (best >= 0 && touched[i] && comp.Find(i) == best) {
        placed_[i] = 1;
        ++placed_count_;
      } else {
        why_not_[i] = touched[i] ? "its matches connect it only to images outside the main mosaic"
                                 : "no usable match with any other image";
      }
    }
    for (int i = 0; i < n; ++i) {
      if (placed_[i]) strips_[graph_.instants()[i].strip].push_back(i);
    }
    for (auto& [strip, list] : strips_) {
      std::sort(list.begin(), list.end(), [&](int a, int b) {
        return graph_.instants()[a].order < graph_.instants()[b].order;
      });
    }
  }

  std::vector<Group> MakeGroups() const {
    std::vector<Group> groups;
    const int step = options_.group_size - 1;
    for (const auto& [strip, list] : strips_) {
      const int n = static_cast<int>(list.size());
      for (int begin = 0; begin == 0 || begin < n - 1; begin += step) {
        Group g;
        g.strip = strip;
        for (int k = begin; k < std::min(n, begin + options_.group_size); ++k) {
          g.instants.push_back(list[k]);
        }
        groups.push_back(std::move(g));
        if (begin + options_.group_size >= n) break;
      }
    }
    return groups;
  }

  // Level 1 and 2: bundle adjustment per group, in parallel, each on its own copy of the
  // state; then each strip's groups chained through their shared instant.
  void GroupAndStrip() {
    const std::vector<Group> groups = MakeGroups();
    std::vector<std::vector<RigState>> solved(groups.size());
    std::vector<SolverSummary> summaries(groups.size());
    std::vector<std::vector<DroppedPair>> drops(groups.size());
    {
      Progress progress(options_.group_size == 2 ? "align: chain" : "align: groups",
                        static_cast<int64_t>(groups.size()), "groups");
      tbb::parallel_for(size_t{0}, groups.size(), [&](size_t g) {
        solved[g] = state_;
        SolveSpec spec;
        spec.level = options_.group_size == 2 ? "chain" : "group";
        spec.instants = groups[g].instants;
        spec.lines = options_.use_lines;
        spec.markers = options_.use_markers;
        summaries[g] = graph_.Solve(spec, &solved[g], &drops[g]);
        progress.Advance();
      });
    }
    SolverSummary total;
    total.level = options_.group_size == 2 ? "chain" : "group";
    for (size_t g = 0; g < groups.size(); ++g) {
      Accumulate(summaries[g], &total);
      graph_.MarkDropped(drops[g]);
    }
    solver_.push_back(total);

    const auto chain_start = std::chrono::steady_clock::now();
    std::set<int> written;
    int chained = 0;
    for (size_t g = 0; g < groups.size(); ++g) {
      const Group& group = groups[g];
      const bool continues = g > 0 && groups[g - 1].strip == group.strip &&
                             written.count(group.instants.front()) > 0;
      if (!options_.strip || !continues) {
        for (int i : group.instants) {
          if (written.insert(i).second) state_[i] = solved[g][i];
        }
        continue;
      }
      // The shared instant as this group solved it and as the chain already holds it.
      const int shared = group.instants.front();
      std::vector<Eigen::Vector2d> src, dst;
      for (int image : graph_.instants()[shared].images) {
        for (const Eigen::Vector3d& ray : graph_.GridRays(image)) {
          src.push_back(graph_.CanvasPoint(solved[g], image, ray));
          dst.push_back(graph_.CanvasPoint(state_, image, ray));
        }
      }
      const Rigid2d motion = FitRigid2d(src, dst, false);
      for (size_t k = 1; k < group.instants.size(); ++k) {
        RigState s = solved[g][group.instants[k]];
        graph_.ApplyPlaneMotion(motion, &s);
        state_[group.instants[k]] = s;
        written.insert(group.instants[k]);
      }
      ++chained;
    }
    if (options_.strip) {
      SolverSummary s;
      s.level = "strip";
      s.problems = chained;
      s.termination = "chained " + std::to_string(chained) + " groups through shared instants";
      s.seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - chain_start).count();
      solver_.push_back(s);
    }
  }

  bool IsAnchor(int instant) const { return anchor_.count(instant) > 0; }

  // Level 3: strips moved rigidly onto their aligned neighbours, reference strip first.
  void AlignStripsOnPlane() {
    const auto start = std::chrono::steady_clock::now();
    // Anchors: the first, middle and last instant of each group.
    for (const Group& g : MakeGroups()) {
      anchor_.insert(g.instants.front());
      anchor_.insert(g.instants[g.instants.size() / 2]);
      anchor_.insert(g.instants.back());
    }
    int reference = strips_.begin()->first;
    if (options_.reference_strip >= 0 && strips_.count(options_.reference_strip)) {
      reference = options_.reference_strip;
    }
    std::set<int> aligned = {reference};
    plane_pairs_.assign(graph_.pairs().size(), 0);
    int moved = 0;
    while (aligned.size() < strips_.size()) {
      // The unaligned strip with the most cross-strip point pairs to aligned strips.
      int best = -1;
      size_t best_count = 0;
      std::vector<int> best_pairs;
      for (const auto& [strip, list] : strips_) {
        if (aligned.count(strip)) continue;
        std::vector<int> anchored, all;
        size_t anchored_points = 0, all_points = 0;
        for (size_t p = 0; p < graph_.pairs().size(); ++p) {
          const PairObservations& po = graph_.pairs()[p];
          if (!po.usable || po.kind != PairKind::kCross) continue;
          const int sa = graph_.instants()[po.instant_a].strip;
          const int sb = graph_.instants()[po.instant_b].strip;
          const int mine = sa == strip ? po.instant_a : sb == strip ? po.instant_b : -1;
          const int other_strip = sa == strip ? sb : sa;
          if (mine < 0 || !aligned.count(other_strip)) continue;
          if (!placed_[po.instant_a] || !placed_[po.instant_b]) continue;
          all.push_back(static_cast<int>(p));
          all_points += po.rays_a.size();
          if (IsAnchor(mine)) {
            anchored.push_back(static_cast<int>(p));
            anchored_points += po.rays_a.size();
          }
        }
        const bool use_anchored = anchored_points >= 3;
        const size_t count = use_anchored ? anchored_points : all_points;
        if (count > best_count) {
          best = strip;
          best_count = count;
          best_pairs = use_anchored ? anchored : all;
        }
      }
      if (best < 0) break;
      std::vector<Eigen::Vector2d> src, dst;
      for (int p : best_pairs) {
        const PairObservations& po = graph_.pairs()[p];
        const bool a_is_mine = graph_.instants()[po.instant_a].strip == best;
        for (size_t k = 0; k < po.rays_a.size(); ++k) {
          const Eigen::Vector2d pa = graph_.CanvasPoint(state_, po.a, po.rays_a[k]);
          const Eigen::Vector2d pb = graph_.CanvasPoint(state_, po.b, po.rays_b[k]);
          src.push_back(a_is_mine ? pa : pb);
          dst.push_back(a_is_mine ? pb : pa);
        }
        plane_pairs_[p] = 1;
      }
      const Rigid2d motion = FitRigid2d(src, dst, true, 2.0);
      for (int i : strips_[best]) graph_.ApplyPlaneMotion(motion, &state_[i]);
      aligned.insert(best);
      ++moved;
    }
    for (const auto& [strip, list] : strips_) {
      if (aligned.count(strip)) continue;
      for (int i : list) {
        placed_[i] = 0;
        why_not_[i] = "strip " + std::to_string(strip) +
                      " has no usable cross-strip match with an aligned strip";
      }
    }
    SolverSummary s;
    s.level = "plane";
    s.problems = moved;
    s.termination = "aligned " + std::to_string(moved) + " strips to strip " +
                    std::to_string(reference);
    s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    solver_.push_back(s);
  }

  std::vector<char> GlobalPairs() const {
    std::vector<char> allowed(graph_.pairs().size(), 0);
    for (size_t p = 0; p < graph_.pairs().size(); ++p) {
      const PairObservations& po = graph_.pairs()[p];
      if (po.kind != PairKind::kCross) {
        allowed[p] = 1;
      } else if (options_.use_loop_closures) {
        allowed[p] = po.inlier_ratio >= options_.loop_closure_min_inlier_ratio;
      } else {
        allowed[p] = !plane_pairs_.empty() && plane_pairs_[p];
      }
    }
    return allowed;
  }

  // Level 4: every placed instant, every admitted pair, one sparse problem.
  void Global() {
    SolveSpec spec;
    spec.level = "global";
    for (size_t i = 0; i < placed_.size(); ++i) {
      if (placed_[i]) spec.instants.push_back(static_cast<int>(i));
    }
    spec.pair_allowed = GlobalPairs();
    spec.lines = options_.use_lines;
    spec.markers = options_.use_markers;
    spec.sparse = true;
    spec.threads = threads_;
    std::vector<DroppedPair> drops;
    Progress progress("align: global", 1, "solve");
    solver_.push_back(graph_.Solve(spec, &state_, &drops));
    progress.Advance();
    graph_.MarkDropped(drops);
    global_pairs_ = spec.pair_allowed;
  }

  CanvasGeometry CanvasOfPlaced() const {
    const Plane& plane = survey_.planes.front();
    const PlaneFrame& frame = graph_.plane();
    double u0 = 1e300, v0 = 1e300, u1 = -1e300, v1 = -1e300;
    for (size_t i = 0; i < placed_.size(); ++i) {
      if (!placed_[i]) continue;
      for (int image : graph_.instants()[i].images) {
        const Camera& c = survey_.cameras[survey_.images[image].camera];
        for (int k = 0; k <= 16; ++k) {
          const double t = k / 16.0;
          for (const Eigen::Vector2d& px :
               {Eigen::Vector2d(t * (c.width - 1), 0), Eigen::Vector2d(t * (c.width - 1), c.height - 1),
                Eigen::Vector2d(0, t * (c.height - 1)), Eigen::Vector2d(c.width - 1, t * (c.height - 1))}) {
            const Eigen::Vector2d u = c.UndistortPixel(px);
            const Eigen::Vector3d ray((u.x() - c.cx) / c.fx, (u.y() - c.cy) / c.fy, 1.0);
            const Eigen::Vector2d q = graph_.CanvasPoint(state_, image, ray);
            const double uu = plane.u_min + q.x() * frame.gsd_m;
            const double vv = plane.v_min + q.y() * frame.gsd_m;
            u0 = std::min(u0, uu), u1 = std::max(u1, uu);
            v0 = std::min(v0, vv), v1 = std::max(v1, vv);
          }
        }
      }
    }
    CanvasGeometry canvas;
    canvas.plane = plane;
    canvas.gsd_m = frame.gsd_m;
    canvas.plane.u_min = u0;
    canvas.plane.u_max = u1;
    canvas.plane.v_min = v0;
    canvas.plane.v_max = v1;
    canvas.width = static_cast<int64_t>(std::ceil((u1 - u0) / canvas.gsd_m)) + 1;
    canvas.height = static_cast<int64_t>(std::ceil((v1 - v0) / canvas.gsd_m)) + 1;
    return canvas;
  }

  Alignment Output() {
    Alignment a;
    a.survey_name = survey_.name;
    a.survey_manifest = survey_.manifest.string();
    a.posed = true;
    a.levels = options_.LevelNames();
    a.canvas = CanvasOfPlaced();
    a.solver = solver_;
    for (size_t i = 0; i < survey_.images.size(); ++i) {
      const SurveyImage& im = survey_.images[i];
      const int inst = graph_.instant_of_image(static_cast<int>(i));
      AlignedImage ai;
      ai.index = static_cast<int>(i);
      ai.path = im.path;
      ai.camera = im.camera;
      ai.strip = im.strip;
      ai.order = im.order;
      ai.placed = placed_[inst];
      if (ai.placed) {
        const Camera& c = survey_.cameras[im.camera];
        const Pose rig = state_[inst].world_from_rig();
        ai.world_from_rig = rig;
        ai.world_from_camera = rig * c.rig_from_camera;
        ai.canvas_from_image = CanvasFromImage(c, rig, a.canvas);
      } else {
        ai.reason = why_not_[inst];
        a.dropped.push_back({ImageName(survey_, static_cast<int>(i)), ai.reason});
      }
      a.images.push_back(std::move(ai));
    }
    const std::vector<char> final_pairs = options_.global ? global_pairs_ : GlobalPairs();
    for (size_t p = 0; p < graph_.pairs().size(); ++p) {
      const PairObservations& po = graph_.pairs()[p];
      PairResidual r;
      r.a = po.a;
      r.b = po.b;
      r.kind = po.kind;
      r.matches = po.matched_points;
      r.inlier_ratio = po.inlier_ratio;
      const bool both_placed = placed_[po.instant_a] && placed_[po.instant_b];
      r.used = po.usable && both_placed && final_pairs[p];
      if (!po.usable) {
        r.dropped = po.unusable;
      } else if (!both_placed) {
        r.dropped = "an image of the pair is not placed";
      } else if (!final_pairs[p]) {
        r.dropped = "cross-strip pair below the loop-closure inlier ratio";
      }
      if (both_placed && !po.rays_a.empty()) {
        const PairFit fit = graph_.FitOf(state_, static_cast<int>(p));
        r.rms_px = fit.rms_px;
        r.median_px = fit.median_px;
        r.max_px = fit.max_px;
      }
      if (r.used && po.kind == PairKind::kCross) ++a.loop_closures;
      if (!r.dropped.empty() && po.usable == false) {
        a.dropped.push_back({"pair " + std::to_string(po.a) + "-" + std::to_string(po.b),
                             r.dropped});
      }
      a.pairs.push_back(std::move(r));
    }
    SetReportedWeights(&a.pairs);
    return a;
  }

  const Survey& survey_;
  AlignOptions options_;
  PoseGraph graph_;
  int threads_;
  std::vector<RigState> state_;
  std::vector<char> placed_;
  std::vector<std::string> why_not_;
  int placed_count_ = 0;
  std::map<int, std::vector<int>> strips_;  // strip id -> placed instants by order
  std::set<int> anchor_;
  std::vector<char> plane_pairs_;
  std::vector<char> global_pairs_;
  std::vector<SolverSummary> solver_;
};

}  // namespace

Result<Alignment> AlignSurvey(const AlignInput& input, const AlignOptions& options) {
  SOFFIT_CHECK(input.survey != nullptr && input.matches != nullptr,
               "AlignSurvey needs a survey and its matches");
  const Status check = options.Check();
  if (!check.ok()) throw StatusError(check);
  if (!input.survey->has_poses()) return AlignWithoutPoses(input, options);
  HierarchicalSolve solve(input, options);
  return solve.Run();
}

}  // namespace soffit
