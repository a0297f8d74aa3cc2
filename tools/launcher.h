// Which executable `soffit` (tools/launcher.cpp) runs for a command line. Header-only and C
// library only, because the launcher links nothing else.
//
// soffit-blend for `soffit blend ...` (tools/blend_main.cpp: the libraries blend needs, not
// OpenCV's and Ceres's), soffit-cli for everything else, `soffit --help` and `--version`
// included. The subcommand is the first argument that is not an option: soffit's own options
// (-q, --quiet, --help, --version) take no value. One that took a value would have to be
// skipped here with it.
#pragma once

#include <cstring>

namespace soffit {

inline constexpr const char* kCliExecutable = "soffit-cli";
inline constexpr const char* kBlendExecutable = "soffit-blend";

inline const char* ExecutableFor(int argc, const char* const* argv) {
  for (int i = 1; i < argc; ++i) {
    if (argv[i][0] == '-') continue;
    return std::strcmp(argv[i], "blend") == 0 ? kBlendExecutable : kCliExecutable;
  }
  return kCliExecutable;
}

}  // namespace soffit
