// What a perfect aligner would write for a synthetic survey: the truth's canvas and its
// image-to-canvas homographies, as an Alignment. For the tests and benchmarks of the stages
// after alignment (rendering and blending on the true geometry).
//
// Thread safety: a pure function of its arguments.
#pragma once

#include <string>

#include "engine/align/alignment.h"
#include "tools/synth/synth_truth.h"

namespace soffit {

inline Alignment AlignmentFromTruth(const SynthTruth& truth, const std::string& manifest = "") {
  Alignment a;
  a.survey_name = "synthetic";
  a.survey_manifest = manifest;
  a.posed = true;
  a.levels = {"global"};
  a.canvas = truth.canvas;
  for (const SynthImageTruth& t : truth.images) {
    AlignedImage im;
    im.index = t.index;
    im.path = t.path;
    im.camera = t.camera;
    im.strip = t.strip;
    im.order = t.order;
    im.placed = true;
    im.world_from_camera = t.world_from_camera;
    im.world_from_rig = t.world_from_rig;
    im.canvas_from_image = t.canvas_from_image / t.canvas_from_image(2, 2);
    a.images.push_back(im);
  }
  return a;
}

}  // namespace soffit
