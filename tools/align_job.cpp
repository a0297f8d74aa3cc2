#include "tools/align_job.h"

#include <malloc.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "engine/align/alignment_json.h"
#include "engine/align/line_observer.h"
#include "engine/align/marker_detector.h"
#include "engine/align/survey_aligner.h"
#include "engine/match/feature_store.h"
#include "engine/match/gray_image.h"
#include "engine/match/survey_image_cache.h"
#include "engine/match/survey_matching.h"
#include "engine/select/frame_selector.h"
#include "io/progress.h"
#include "tools/command_util.h"
#include "tools/memory_plan.h"

namespace soffit {
namespace {

// Reads each posed image once more and runs `observe` on it, in parallel; the results are
// gathered in image order so the run is deterministic.
template <typename T, typename Observe>
std::vector<T> ForEachImage(const Survey& survey, const char* stage, Observe observe) {
  std::vector<std::vector<T>> per_image(survey.images.size());
  Progress progress(stage, static_cast<int64_t>(survey.images.size()), "images");
  tbb::parallel_for(size_t{0}, survey.images.size(), [&](size_t i) {
    Result<GrayImage> image = GrayImage::Read(survey.images[i].file);
    ThrowIfError(image.status());
    per_image[i] = observe(static_cast<int>(i), image->view());
    progress.Advance();
  });
  std::vector<T> all;
  for (auto& v : per_image) all.insert(all.end(), v.begin(), v.end());
  return all;
}

// The run's budget as every matching pass of the job plans against it (bytes 0: none).
struct MatchBudget {
  int64_t bytes = 0;
  int threads = 1;
};

// `options` (its max_pyramids the most any pass holds) fitted to `budget` beside what the job
// holds while the pass runs: `held_bytes` already, and the pass's result of up to
// `result_pairs` pairs (PlanMatchMemory). As many pyramids as fit and, when fewer threads than
// the run's fit, TBB's pool capped for as long as `fewer` lives.
SurveyMatchOptions FitMatching(const MatchBudget& budget, const Survey& survey,
                               SurveyMatchOptions options, int64_t held_bytes,
                               int64_t result_pairs, std::optional<tbb::global_control>* fewer) {
  if (budget.bytes <= 0) return options;
  held_bytes += MatchResultBytes(result_pairs, options.max_points_per_pair);
  const MatchMemoryPlan mp = ValueOrThrow(
      PlanMatchMemory(survey, budget.bytes, budget.threads, options.max_pyramids, held_bytes));
  if (!Progress::quiet() && (mp.max_pyramids < options.max_pyramids || mp.threads < budget.threads)) {
    std::fprintf(stderr,
                 "align: --memory %s holds %d image pyramids on %d thread(s) while matching, "
                 "beside %s of matches\n",
                 FormatBytes(static_cast<double>(budget.bytes)).c_str(), mp.max_pyramids,
                 mp.threads, FormatBytes(static_cast<double>(held_bytes)).c_str());
  }
  options.max_pyramids = mp.max_pyramids;
  if (mp.threads < budget.threads) {
    fewer->emplace(tbb::global_control::max_allowed_parallelism, mp.threads);
  }
  return options;
}

// A second chance for pairs that failed under the rough poses' prediction: with the first
// solve's canvas_from_image the prediction is off by pixels, not decimetres, so the guided
// stages can find what SIFT could not.
int RetryFailedPairs(const Survey& survey, const SurveyMatchOptions& match_options,
                     const MatchBudget& budget, const FeatureStore& store, const Alignment& first,
                     SurveyMatches* matches) {
  std::vector<SurveyPair> retry;
  std::vector<size_t> slot;
  for (size_t m = 0; m < matches->matches.size(); ++m) {
    const SurveyMatch& sm = matches->matches[m];
    const AlignedImage& a = first.images[sm.pair.a];
    const AlignedImage& b = first.images[sm.pair.b];
    if (sm.match.ok || !a.placed || !b.placed) continue;
    SurveyPair p = sm.pair;
    Eigen::Matrix3d a_from_b = a.canvas_from_image.inverse() * b.canvas_from_image;
    p.predicted_a_from_b = a_from_b / a_from_b(2, 2);
    retry.push_back(p);
    slot.push_back(m);
  }
  if (retry.empty()) return 0;
  std::optional<tbb::global_control> fewer;
  const SurveyMatchOptions options =
      FitMatching(budget, survey, match_options, HeldMatchBytes(*matches),
                  static_cast<int64_t>(retry.size()), &fewer);
  Progress progress("align: rematch", static_cast<int64_t>(retry.size()), "pairs");
  const SurveyMatches again = ValueOrThrow(MatchSurveyPairs(survey, options, store, retry, &progress));
  progress.Finish();
  int recovered = 0;
  for (size_t k = 0; k < retry.size(); ++k) {
    if (!again.matches[k].match.ok) continue;
    matches->matches[slot[k]] = again.matches[k];
    --matches->failed;
    ++recovered;
  }
  return recovered;
}

// Matches of `undistorted` (whose cameras carry a lens the matcher undistorted with) back to
// the recorded pixels of the same images: every point through Camera::DistortPixel. The
// pair's homography stays as it was, in undistorted pixels: it only seeds the solve's chain.
void RecordedPixels(const Survey& undistorted, SurveyMatches* matches) {
  for (SurveyMatch& sm : matches->matches) {
    const Camera& ca = undistorted.cameras[undistorted.images[sm.pair.a].camera];
    const Camera& cb = undistorted.cameras[undistorted.images[sm.pair.b].camera];
    for (PointPair& p : sm.match.pairs) {
      p.point_in_a = ca.DistortPixel(p.point_in_a);
      p.point_in_b = cb.DistortPixel(p.point_in_b);
    }
  }
}

std::vector<MarkerObservation> ObserveMarkers(const Survey& survey) {
  const MarkerDetectorOptions options;
  return ForEachImage<MarkerObservation>(
      survey, "align: markers", [&](int i, const GrayImageView& view) {
        const SurveyImage& im = survey.images[i];
        const Camera& camera = survey.cameras[im.camera];
        const Pose world_from_camera = im.rough_pose->world_from_rig * camera.rig_from_camera;
        std::vector<MarkerObservation> out;
        for (const MarkerDetection& d :
             DetectMarkers(view, camera, world_from_camera, survey.markers, options)) {
          out.push_back({i, d.marker, d.centre_undistorted});
        }
        return out;
      });
}

// Structure lines are looked for where a first solve puts them, which is far closer than the
// rough poses, so the gradient search can stay narrow and not lock onto a board joint.
std::vector<LineSamples> ObserveLines(const Survey& survey, const Alignment& first) {
  const LineObserverOptions options;
  return ForEachImage<LineSamples>(
      survey, "align: lines", [&](int i, const GrayImageView& view) {
        std::vector<LineSamples> out;
        const AlignedImage& ai = first.images[i];
        if (!ai.placed || !ai.world_from_camera) return out;
        const Camera& camera = survey.cameras[survey.images[i].camera];
        for (const LineObservation& o :
             ObserveLines(view, camera, *ai.world_from_camera, survey.lines, options)) {
          out.push_back({i, o.line, o.samples});
        }
        return out;
      });
}

}  // namespace

void PrintAlignSummary(const AlignJobResult& result, const std::string& output) {
  const Alignment& a = result.alignment;
  const SurveyMatches& matches = result.matches;
  const int markers = result.markers, lines = result.lines;
  int placed = 0, used = 0;
  for (const AlignedImage& im : a.images) placed += im.placed;
  for (const PairResidual& p : a.pairs) used += p.used;
  std::fprintf(stderr, "align: placed %d of %zu images; %d of %zu pairs used (%d reused from the "
               "store, %d not matched), %d loop closures, %d marker and %d line observations\n",
               placed, a.images.size(), used, a.pairs.size(), matches.reused, matches.failed,
               a.loop_closures, markers, lines);
  for (const SolverSummary& s : a.solver) {
    std::fprintf(stderr, "align: %-6s %3d problem(s), %7d residuals, %4d iterations, %.2f s: %s\n",
                 s.level.c_str(), s.problems, s.residuals, s.iterations, s.seconds,
                 s.termination.c_str());
  }
  for (size_t i = 0; i < a.dropped.size() && i < 10; ++i) {
    std::fprintf(stderr, "align: left out %s: %s\n", a.dropped[i].what.c_str(),
                 a.dropped[i].reason.c_str());
  }
  if (a.dropped.size() > 10) {
    std::fprintf(stderr, "align: ... and %zu more left out (listed in %s)\n",
                 a.dropped.size() - 10, output.c_str());
  }
  std::printf("%s\n", output.c_str());
}

void AddAlignJobOptions(CLI::App* cmd, AlignJobOptions* options) {
  cmd->add_option("--align-levels", options->levels,
                  "Comma-separated hierarchy levels: group,strip,plane,global (or chain)");
  cmd->add_option("--group-size", options->align.group_size, "Instants per group")
      ->check(CLI::Range(2, 1000));
  cmd->add_flag("--select", options->select,
                "Drop blurred and redundant instants first (docs/frame-selection.md)");
  cmd->add_option("--select-band-low", options->select_low, "Selection: lowest overlap kept");
  cmd->add_option("--select-band-high", options->select_high, "Selection: overlap aimed for");
  cmd->add_flag("--no-lines", options->no_lines, "Leave structure lines out");
  cmd->add_flag("--no-markers", options->no_markers, "Leave surveyed markers out");
  cmd->add_flag("--no-loop-closures", options->no_loop_closures,
                "Leave cross-strip pairs out of the global problem (the plane step still "
                "uses its anchors)");
  cmd->add_option("--loop-closure-ratio", options->align.loop_closure_min_inlier_ratio,
                  "Inlier ratio a cross-strip pair needs to enter the global problem");
  cmd->add_option("--lens-terms", options->align.lens_terms,
                  "Pose-less input: radial lens terms estimated per camera (0 none, 1 k1, "
                  "2 k1 and k2)")
      ->check(CLI::Range(0, 2));
  cmd->add_flag_callback(
      "--lens-centre", [options] { options->lens_centre = 1; },
      "Pose-less input: estimate the lens's distortion centre too (default: in the solves "
      "after a rematch)");
  cmd->add_flag_callback(
      "--no-lens-centre", [options] { options->lens_centre = 0; },
      "Pose-less input: hold the lens's distortion centre at the image centre");
  cmd->add_option("--lens-centre-sigma", options->align.lens_centre_sigma,
                  "Pose-less input: prior sigma of the distortion centre, as a fraction of the "
                  "half diagonal");
  cmd->add_option("--lens-rematches", options->lens_rematches,
                  "Pose-less input: times to match again with the estimated lens and solve "
                  "again (0: keep the first matches; default 2)")
      ->check(CLI::Range(0, 5));
  cmd->add_option("--loss", options->loss, "Robust loss on matches: huber, cauchy or none")
      ->check(CLI::IsMember({"huber", "cauchy", "none"}));
  cmd->add_option("--loss-scale", options->align.loss_scale_px, "Robust loss scale, canvas pixels");
  cmd->add_option("--points-per-pair", options->align.max_points_per_pair,
                  "Point pairs per matched pair in the bundle adjustment");
  cmd->add_option("--along-neighbours", options->match.plan.along_neighbours,
                  "Match each frame with this many next instants of its strip");
  cmd->add_option("--max-pyramids", options->match.max_pyramids,
                  "Image pyramids held in memory at once while matching");
  cmd->add_option("--threads", options->threads, "Worker threads (default: every core)");
}

// Per match, beside its points: the SurveyMatch itself and its failure line's heap block.
constexpr int64_t kMatchOverheadBytes = static_cast<int64_t>(sizeof(SurveyMatch)) + 64;

int64_t HeldMatchBytes(const SurveyMatches& matches) {
  int64_t held = 0;
  for (const SurveyMatch& m : matches.matches) {
    held += static_cast<int64_t>(m.match.pairs.capacity() * sizeof(PointPair)) + kMatchOverheadBytes;
  }
  return held;
}

int64_t MatchResultBytes(int64_t pairs, int max_points_per_pair) {
  const int64_t points = max_points_per_pair > 0 ? max_points_per_pair : 1000;
  return pairs * (points * static_cast<int64_t>(sizeof(PointPair)) + kMatchOverheadBytes);
}

Result<MatchMemoryPlan> PlanMatchMemory(const Survey& survey, int64_t budget, int threads,
                                        int max_pyramids, int64_t held_bytes) {
  MatchMemoryPlan p;
  p.fixed_bytes = kFixedOverheadBytes + held_bytes;
  int64_t largest = 0;
  for (const Camera& c : survey.cameras) {
    const int64_t px = int64_t{c.width} * c.height;
    largest = std::max(largest, px);
    if (NeedsUndistortion(c)) p.fixed_bytes += 6 * px;
  }
  p.loader_bytes = 21 * largest;
  p.pyramid_bytes = largest * 4 / 3 + (int64_t{256} << 10);
  auto pyramids = [&](int t) {
    return (budget - p.fixed_bytes - t * p.loader_bytes) / p.pyramid_bytes;
  };
  const int want = std::min(max_pyramids, 16);
  p.threads = std::max(threads, 1);
  while (p.threads > 1 && pyramids(p.threads) < want) --p.threads;
  const int64_t fit = pyramids(p.threads);
  if (fit < 2) {
    return Status::Invalid(
        "--memory " + FormatBytes(static_cast<double>(budget)) +
        " cannot hold matching (two image pyramids and one image being read): give at least " +
        FormatBytes(static_cast<double>(p.fixed_bytes + p.loader_bytes + 2 * p.pyramid_bytes)));
  }
  p.max_pyramids = static_cast<int>(std::min<int64_t>(fit, max_pyramids));
  return p;
}

Result<int> PointsPerPairForBudget(const SurveyMatches& matches, int64_t budget,
                                   int max_points_per_pair) {
  const int64_t held = HeldMatchBytes(matches);
  int64_t pairs = 0;
  for (const SurveyMatch& m : matches.matches) pairs += m.match.ok;
  if (pairs == 0) return max_points_per_pair;
  const int64_t beside = kFixedOverheadBytes + held + pairs * kSolveBytesPerPair;
  const int64_t fit = (budget - beside) / (pairs * kSolveBytesPerPoint);
  if (fit < 4) {
    return Status::Invalid("--memory " + FormatBytes(static_cast<double>(budget)) +
                           " cannot hold the bundle adjustment of " + std::to_string(pairs) +
                           " matched pairs (4 points each): give at least " +
                           FormatBytes(static_cast<double>(beside + 4 * pairs * kSolveBytesPerPoint)));
  }
  return static_cast<int>(std::min<int64_t>(fit, max_points_per_pair));
}

AlignJobResult RunAlignJob(const Survey& full, const std::string& manifest,
                           AlignJobOptions args, const std::filesystem::path& store_root) {
  ThrowIfError(args.align.SetLevels(args.levels));
  args.align.loss = args.loss == "cauchy" ? RobustLoss::kCauchy
                    : args.loss == "none" ? RobustLoss::kNone
                                          : RobustLoss::kHuber;
  args.align.use_lines = !args.no_lines;
  args.align.use_markers = !args.no_markers;
  args.align.use_loop_closures = !args.no_loop_closures;
  // By default the centre is held in the solve from the first matches and freed in the
  // solves after a rematch (AlignJobOptions::lens_centre).
  args.align.lens_centre = args.lens_centre == 1;
  args.align.threads = args.threads;
  ThrowIfError(args.align.Check());
  ThrowIfError(args.match.match.Check());
  const int threads = args.threads > 0 ? args.threads : tbb::info::default_concurrency();
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  const auto start = std::chrono::steady_clock::now();


  // Frame selection works on whole instants; the alignment is solved on the kept ones and
  // reported for every image, the dropped ones with the selector's reason.
  std::vector<int> kept(full.images.size());
  for (size_t i = 0; i < kept.size(); ++i) kept[i] = static_cast<int>(i);
  std::vector<DroppedFrame> deselected;
  Survey survey = full;
  if (args.select) {
    FrameSelectorOptions so;
    so.overlap_low = args.select_low;
    so.overlap_high = args.select_high;
    ThrowIfError(so.Check());
    const FrameSelection selection = FrameSelector(so).Select(full);
    kept = selection.kept_images;
    deselected = selection.dropped;
    survey = SelectedSurvey(full, selection);
    std::fprintf(stderr, "align: selection kept %zu of %zu images\n", kept.size(),
                 full.images.size());
  }

  // The job holds matches only to solve with them, and no solve reads more points of a pair
  // than --points-per-pair (a budget only lowers it): the matcher keeps that many, the best
  // spread over the overlap. Its default, 300, held 5 times as many at 60: about 80 MB of
  // points on the large preset's 7,982 pairs (heaptrack) against 23 MB at most now. The
  // store keeps every match whole, so this changes nothing a rerun reuses.
  args.match.max_points_per_pair = args.align.max_points_per_pair;
  const FeatureStore store(store_root);
  const MatchBudget budget{args.memory_budget, threads};
  // The most pairs a pass can return: the planned ones and, pose-less, the coarse pass's
  // cross pairs (up to coarse_cross_candidates per image and neighbouring strip).
  int64_t most_pairs = static_cast<int64_t>(PlanSurveyPairs(survey, args.match.plan).size());
  if (!survey.has_poses()) {
    most_pairs +=
        2 * static_cast<int64_t>(survey.images.size()) * args.match.coarse_cross_candidates;
  }
  SurveyMatches matches;
  {
    std::optional<tbb::global_control> fewer;
    const SurveyMatchOptions options =
        FitMatching(budget, survey, args.match, 0, most_pairs, &fewer);
    Progress progress("align: match", 0, "pairs");
    matches = ValueOrThrow(MatchSurvey(survey, options, store, &progress));
    progress.Finish();
  }

  if (args.memory_budget > 0) {
    const int fit = ValueOrThrow(
        PointsPerPairForBudget(matches, args.memory_budget, args.align.max_points_per_pair));
    if (fit < args.align.max_points_per_pair) {
      if (!Progress::quiet()) {
        std::fprintf(stderr,
                     "align: --memory %s holds %d of --points-per-pair %d point pairs per pair "
                     "in the bundle adjustment\n",
                     FormatBytes(static_cast<double>(args.memory_budget)).c_str(), fit,
                     args.align.max_points_per_pair);
      }
      args.align.max_points_per_pair = fit;
    }
  }

  AlignInput input{&survey, &matches, {}, {}};
  if (survey.has_poses() && args.align.use_markers && !survey.markers.empty()) {
    input.markers = ObserveMarkers(survey);
  }
  // Each solve frees millions of small blocks (Ceres's residual blocks, the pose graph's
  // costs) whose pages glibc would keep through the passes and the render that follow, none
  // of which reuses blocks of those sizes. So they go back.
  const auto solve = [&input](const AlignOptions& options) {
    Alignment solved = ValueOrThrow(AlignSurvey(input, options));
    malloc_trim(0);
    return solved;
  };
  Alignment a = solve(args.align);
  // A pose-less solve that estimated a lens matched distorted photos, which no homography
  // maps onto each other: the matcher's geometric filter kept only the points a homography
  // fits, from the middle of each overlap (on the demo survey, 3 of 88 cross-strip pairs
  // passed the loop-closure inlier ratio). So match again with the estimated lens as the
  // cameras' calibration, which has the matcher undistort every image first, take the points
  // back to the recorded pixels through the same lens, and solve again, the lens with it.
  // Only a lens that moves some pixel by more than kRematchMinLensPx is worth it (its radial
  // displacement, out to the frame's corners at rho = 1).
  const auto lens_estimated = [](const Alignment& al) {
    return std::any_of(al.lenses.begin(), al.lenses.end(), [](const AlignedLens& l) {
      double most = 0;
      for (double rho = 0.05; rho <= 1.0 + 1e-9; rho += 0.05) {
        most =
            std::max(most, l.focal_px * rho * std::abs(l.k1 * rho * rho + l.k2 * std::pow(rho, 4)));
      }
      return l.estimated && most > kRematchMinLensPx;
    });
  };
  for (int pass = 0; pass < args.lens_rematches && !survey.has_poses() && lens_estimated(a);
       ++pass) {
    Survey undistorted = survey;
    undistorted.cameras = AlignedCameras(a, survey.cameras);
    {
      // The first pass's matches stay held until the new ones replace them.
      std::optional<tbb::global_control> fewer;
      const SurveyMatchOptions options = FitMatching(budget, undistorted, args.match,
                                                     HeldMatchBytes(matches), most_pairs, &fewer);
      Progress progress("align: match with the lens of pass " + std::to_string(pass + 1), 0,
                        "pairs");
      matches = ValueOrThrow(MatchSurvey(undistorted, options, store, &progress));
      progress.Finish();
    }
    RecordedPixels(undistorted, &matches);
    if (args.lens_centre < 0) args.align.lens_centre = true;
    a = solve(args.align);
  }
  if (RetryFailedPairs(survey, args.match, budget, store, a, &matches) > 0) {
    a = solve(args.align);
  }
  if (survey.has_poses() && args.align.use_lines && !survey.lines.empty()) {
    input.lines = ObserveLines(survey, a);
    if (args.memory_budget > 0 && !input.lines.empty()) {
      // The line samples are residuals of the last solve too: make room for them.
      int64_t samples = 0;
      for (const LineSamples& l : input.lines) samples += static_cast<int64_t>(l.samples.size());
      args.align.max_points_per_pair = ValueOrThrow(PointsPerPairForBudget(
          matches, args.memory_budget - samples * kSolveBytesPerPoint,
          args.align.max_points_per_pair));
    }
    if (!input.lines.empty()) a = solve(args.align);
  }
  a.survey_manifest = manifest;

  if (args.select) {
    // Back to the full survey's indices.
    Alignment expanded = a;
    expanded.images.clear();
    std::vector<int> slot(full.images.size(), -1);
    for (size_t k = 0; k < kept.size(); ++k) slot[kept[k]] = static_cast<int>(k);
    for (size_t i = 0; i < full.images.size(); ++i) {
      AlignedImage im;
      if (slot[i] >= 0) {
        im = a.images[slot[i]];
      } else {
        const SurveyImage& s = full.images[i];
        im.path = s.path, im.camera = s.camera, im.strip = s.strip, im.order = s.order;
        im.reason = "left out by frame selection";
        for (const DroppedFrame& d : deselected) {
          if (d.image == static_cast<int>(i)) im.reason = "frame selection: " + d.reason;
        }
        expanded.dropped.push_back({"image " + std::to_string(i) + " (" + s.path + ")", im.reason});
      }
      im.index = static_cast<int>(i);
      expanded.images.push_back(std::move(im));
    }
    for (PairResidual& p : expanded.pairs) p.a = kept[p.a], p.b = kept[p.b];
    a = std::move(expanded);
  }
  a.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  AlignJobResult result;
  result.alignment = std::move(a);
  result.matches = std::move(matches);
  result.markers = static_cast<int>(input.markers.size());
  result.lines = static_cast<int>(input.lines.size());
  return result;
}

}  // namespace soffit
