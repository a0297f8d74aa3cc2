#include "tools/cli.h"
#include "tools/commands.h"

// soffit-blend: `soffit blend` alone, run by `soffit` (tools/launcher.cpp) for that command.
//
// Why a second executable. Linked with --as-needed, it loads the 16 libraries blend uses
// (libtiff and its codecs, TBB, the C++ runtime) instead of soffit-cli's 49 (OpenCV, Ceres and
// what they bring, X11 included, for the other commands): the dynamic loader maps and
// relocates each one and faults in its pages, 14 ms of every start on this project's machines
// against 5 ms, and the pages stay in the process. `soffit blend` is the drop-in for Enblend
// in a Hugin workflow, run once per panorama in scripts, where a 0.4 s blend spends that
// start-up on every call. soffit-cli keeps the blend command too.
int main(int argc, char** argv) {
  return soffit::RunCli(argc, argv, SOFFIT_VERSION, {soffit::AddBlendCommand});
}
