// Where the shipped default crack model is found (models/crack_default.yml.gz in the source
// tree, trained on synthetic patches only; docs/cracks.md says how to rebuild it).
//
// Search order: $SOFFIT_CRACK_MODEL; <executable dir>/../share/soffit/crack_default.yml.gz
// (an installed tree); <executable dir>/crack_default.yml.gz; the source tree's models/
// folder as configured at build time.
#pragma once

#include <filesystem>

#include "io/status.h"

namespace soffit {

constexpr const char* kDefaultCrackModelName = "crack_default.yml.gz";

Result<std::filesystem::path> DefaultCrackModelPath();

}  // namespace soffit
