#include "tools/synth/synth_scene.h"

namespace soffit {

Result<SynthScene> BuildSynthScene(const SynthParams& params) {
  Result<SynthLayout> layout = SynthLayout::Create(params);
  if (!layout.ok()) return layout.status();
  auto surface = std::make_shared<const SynthSurface>(params, layout->plane());
  return SynthScene{std::move(layout).value(), std::move(surface)};
}

}  // namespace soffit
