// The tests' name for AlignmentFromTruth (tools/synth/truth_alignment.h): what a perfect
// aligner would write for a synthetic survey.
#pragma once

#include "tools/synth/truth_alignment.h"

namespace soffit::testing {

using soffit::AlignmentFromTruth;

}  // namespace soffit::testing
