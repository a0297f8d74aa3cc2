// A whole synthetic scene: the capture layout and the surface it photographs, both pure
// functions of one SynthParams. This is what the generator renders from and what
// LoadSynthTruth() rebuilds.
//
// Thread safety: immutable after BuildSynthScene(); share it read-only (the surface is held
// by shared_ptr so evaluators can keep it alive on their own). Memory: O(images) for the
// layout plus the surface's crack network.
#pragma once

#include <memory>

#include "io/status.h"
#include "tools/synth/synth_layout.h"
#include "tools/synth/synth_params.h"
#include "tools/synth/synth_surface.h"

namespace soffit {

struct SynthScene {
  SynthLayout layout;
  std::shared_ptr<const SynthSurface> surface;
};

// Checks the parameters, lays out the capture (which fixes the plane's extent) and then
// draws the surface over that extent.
Result<SynthScene> BuildSynthScene(const SynthParams& params);

}  // namespace soffit
