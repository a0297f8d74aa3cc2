// Aligns a matched survey: solves where every image lies on the canvas, hierarchically
// (group -> strip -> plane -> global, align_options.h), with Ceres.
//
// Posed surveys solve one rig pose per instant (the rig's cameras share it, so the rig's
// fixed geometry holds exactly) against point matches back-projected onto the canvas plane,
// structure-line samples, marker observations and the rough poses as priors.
// Pose-less surveys (folder form) solve a canvas_from_image homography per image with the
// crack-detection paper's distortion term instead; the canvas is then in the reference
// image's pixels (its first image of the reference strip keeps identity).
//
// What is never done: place an image or strip that no match connects to the rest. Such
// images are returned with placed == false and a reason, and listed in Alignment::dropped.
//
// Thread safety: AlignSurvey is reentrant. Group problems are solved in parallel on TBB's
// pool; the global problem uses `threads` Ceres threads.
// Memory: the problems hold at most max_points_per_pair point pairs per pair: about a
// kilobyte per point pair in Ceres, so ~60 MB per thousand pairs at the default.
#pragma once

#include <vector>

#include "engine/align/align_options.h"
#include "engine/align/alignment.h"
#include "engine/match/survey_matching.h"
#include "io/survey.h"

namespace soffit {

struct AlignInput {
  const Survey* survey = nullptr;
  const SurveyMatches* matches = nullptr;
  std::vector<LineSamples> lines;          // optional
  std::vector<MarkerObservation> markers;  // optional
};

// Throws StatusError on misuse (options failing Check(), indices out of range). A survey
// that cannot be aligned at all (no usable pair) is an Invalid status.
Result<Alignment> AlignSurvey(const AlignInput& input, const AlignOptions& options);

}  // namespace soffit
