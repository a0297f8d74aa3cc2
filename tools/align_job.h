// The alignment job that `soffit align` and `soffit mosaic` share: select, match, observe
// markers and lines, solve (docs/alignment.md). Options are registered on either command
// with AddAlignJobOptions, so both spell every flag the same way.
// Thread safety: RunAlignJob runs one job at a time on TBB's pool.
#pragma once

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>

#include "engine/align/align_options.h"
#include "engine/align/alignment.h"
#include "engine/match/survey_matching.h"
#include "io/status.h"
#include "io/survey.h"

namespace soffit {

// A pose-less lens that moves no pixel of its frame by more than this is not worth matching
// again for (a distortion-free survey's estimate is a few hundredths of a pixel).
inline constexpr double kRematchMinLensPx = 0.5;

struct AlignJobOptions {
  std::string levels = "group,strip,plane,global";
  std::string loss = "huber";
  int threads = 0;
  bool select = false;
  double select_low = 0.55, select_high = 0.65;
  bool no_lines = false;
  bool no_markers = false;
  bool no_loop_closures = false;
  // Pose-less input whose solve estimated a lens that moves some pixel of the frame by more
  // than kRematchMinLensPx: times to match again with it (the matcher undistorting every
  // image) and solve again (RunAlignJob; docs/alignment.md). Each costs about one more
  // matching of the survey (a distortion-free survey's lens stays under kRematchMinLensPx and
  // costs none). On the demo survey's folder form (camera column, centre freed after a
  // rematch) the first took the registration median from 3.6 to about 0.6 px and the second
  // to 0.36-0.62 px (two runs); further ones scattered between 0.27 and 0.88 px, with no
  // trend, around the folder form's floor there (0.41-0.46 px on the distortion-free survey).
  int lens_rematches = 2;
  // Estimate the lens's distortion centre (AlignOptions::lens_centre): 1 on, 0 off, -1 (the
  // default) held in the solve from the first matches and free in the solves after a
  // rematch. From the first matches of distorted photos the free centre made things worse
  // (demo folder form: 3.57 px held, 4.48 px free); after a rematch it is what takes the
  // median below a pixel. So without a rematch (none asked for, or a lens too weak for one)
  // the default solve is the centre-held one.
  int lens_centre = -1;
  AlignOptions align;
  SurveyMatchOptions match;
  // The run's --memory (0: none). Matching then holds as many image pyramids, on as many
  // threads, as fit in it (PlanMatchMemory); the other stages hold what they hold.
  int64_t memory_budget = 0;
};

// How matching fits a memory budget: the fixed overhead (tools/memory_plan.h), one undistortion
// table per distorted camera (6 bytes per pixel), per loading thread one image being read
// (decoded colour, grey, undistorted, pyramid: about 6 bytes per pixel) and its feature
// detection (SIFT on the coarsest level, doubled: Gaussian and difference octaves in floats;
// corners at full resolution: about 15 bytes per pixel), and the rest for pyramids (4/3 of the
// grey image plus features). Threads are given up, down to one, before pyramids fall below
// 16 (fewer pyramids re-read images; fewer threads only slow the loads). `held_bytes` is what
// the job holds outside the matcher while it runs: the matches it is about to return (the
// first pass: MatchResultBytes of the planned pairs) and, on a second pass, the first pass's
// matches too (HeldMatchBytes). On the large preset at 512 MiB they were 60-100 MB while the
// job's matcher kept 300 points per pair (25 MiB at the 60 it keeps now), and a plan without
// them spent that on pyramids: 523.5 MiB of RSS from a full store, 594 MiB matching fresh.
struct MatchMemoryPlan {
  int threads = 1;
  int max_pyramids = 2;
  int64_t fixed_bytes = 0;   // overhead, undistortion tables and `held_bytes`
  int64_t loader_bytes = 0;  // per loading thread
  int64_t pyramid_bytes = 0;
};
// Fails (naming --memory and the least that fits) when not even two pyramids and one thread fit.
Result<MatchMemoryPlan> PlanMatchMemory(const Survey& survey, int64_t budget, int threads,
                                        int max_pyramids, int64_t held_bytes);

// What `matches` hold in memory: their point pairs, and per match its struct and failure line.
int64_t HeldMatchBytes(const SurveyMatches& matches);
// The most a matcher's result of `pairs` pairs can hold with `max_points_per_pair` kept points
// each (0, keep all, is planned as 1000: the guided stages rarely keep more).
int64_t MatchResultBytes(int64_t pairs, int max_points_per_pair);

// The bundle adjustment's problems take about kSolveBytesPerPoint per point pair (Ceres's
// residual block, cost functor, Jacobian block and its structure) and kSolveBytesPerPair per
// matched pair (its record in the pose graph, Ceres's per-block bookkeeping, the loop
// closures and the previous solve's alignment, which scale with the pairs). Measured on the
// large preset (7,090 matched pairs, `soffit align --select --memory 512MiB` with
// --points-per-pair 20 and 41, VmHWM sampled in the first global solve): 887 bytes more RSS
// per point, and at no points 42 MiB (6.2 KB a pair) above the overhead and matches held.
// The most points per pair (<= max_points_per_pair) whose problem fits `budget` beside the
// overhead and the matches held; fails, naming --memory and the least that fits, below 4.
constexpr int64_t kSolveBytesPerPoint = 1024;
constexpr int64_t kSolveBytesPerPair = 8 << 10;
Result<int> PointsPerPairForBudget(const SurveyMatches& matches, int64_t budget,
                                   int max_points_per_pair);

void AddAlignJobOptions(CLI::App* cmd, AlignJobOptions* options);

struct AlignJobResult {
  Alignment alignment;  // indices of `survey` (deselected images unplaced, with the reason)
  SurveyMatches matches;  // of the selected survey; for the summary
  int markers = 0;        // marker observations used
  int lines = 0;          // line sample sets used
};

// `survey` is loaded and its images checked; `manifest` is how the user named it (for
// alignment.json); `store` is the feature/match folder. Throws StatusError on failure.
AlignJobResult RunAlignJob(const Survey& survey, const std::string& manifest,
                           AlignJobOptions options, const std::filesystem::path& store);

// The closing lines on stderr, then `output` on stdout.
void PrintAlignSummary(const AlignJobResult& result, const std::string& output);

}  // namespace soffit
