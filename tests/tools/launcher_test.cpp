// The `soffit` launcher (tools/launcher.cpp): which executable it runs for a command line, and
// that `soffit blend` then runs without the libraries of OpenCV and Ceres loaded, which the
// other commands load (glibc's loader lists every library it maps under LD_DEBUG=files).
#include "tools/launcher.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "tests/support/cli.h"

namespace soffit {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StrEq;
using soffit::testing::RunSoffit;

const char* For(std::vector<const char*> argv) {
  argv.insert(argv.begin(), "soffit");
  return ExecutableFor(static_cast<int>(argv.size()), argv.data());
}

TEST(LauncherTest, RunsSoffitBlendForTheBlendCommandAndSoffitCliForTheRest) {
  EXPECT_THAT(For({"blend", "a.tif", "-o", "out"}), StrEq(kBlendExecutable));
  EXPECT_THAT(For({"-q", "blend", "a.tif"}), StrEq(kBlendExecutable));
  EXPECT_THAT(For({"--quiet", "blend", "--help"}), StrEq(kBlendExecutable));
  EXPECT_THAT(For({"render", "survey", "blend"}), StrEq(kCliExecutable));  // a path named blend
  EXPECT_THAT(For({"-q", "mosaic", "survey"}), StrEq(kCliExecutable));
  EXPECT_THAT(For({"--version"}), StrEq(kCliExecutable));
  EXPECT_THAT(For({"--help"}), StrEq(kCliExecutable));
  EXPECT_THAT(For({}), StrEq(kCliExecutable));
  EXPECT_THAT(For({"blender"}), StrEq(kCliExecutable));
}

// What glibc's loader reports mapping for `soffit ARGS` (its LD_DEBUG=files listing).
std::string LoaderListing(const std::string& args) {
  const std::string command =
      "LD_DEBUG=files " + std::string(SOFFIT_CLI) + " " + args + " 2>&1 >/dev/null";
  std::string out;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return out;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), pipe)) > 0) out.append(buf, n);
  ::pclose(pipe);
  return out;
}

TEST(LauncherTest, BlendRunsWithoutTheOtherCommandsLibraries) {
  const auto blend = RunSoffit("-q blend --help");
  ASSERT_EQ(blend.exit_code, 0) << blend.err;
  EXPECT_THAT(blend.out, HasSubstr("Blend pre-warped RGBA layers"));

  const std::string blend_libs = LoaderListing("-q blend --help");
  EXPECT_THAT(blend_libs, HasSubstr("libtiff"));
  EXPECT_THAT(blend_libs, Not(HasSubstr("libopencv")));
  EXPECT_THAT(blend_libs, Not(HasSubstr("libglog")));  // Ceres's (Ceres itself is linked static)
  // The same listing shows them where they are loaded: the checks above can fail.
  const std::string info_libs = LoaderListing("-q info --help");
  EXPECT_THAT(info_libs, HasSubstr("libopencv"));
  EXPECT_THAT(info_libs, HasSubstr("libglog"));
}

}  // namespace
}  // namespace soffit
