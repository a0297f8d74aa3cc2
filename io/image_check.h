// Checks that every image a survey names exists, can be read, and has its camera's size.
//
// Only headers are read (OpenImageIO opens the file and parses its header), plus, for JPEG,
// the file's last 4 KiB: libjpeg decodes a truncated JPEG without an error (the missing rows
// come out grey), so a JPEG without its end-of-image marker is reported as truncated here.
// Checking 10,000 images takes seconds, not minutes. Other damage inside compressed data is
// found when the pixels are read, and fails the run there.
// Thread safety: reentrant; checks run in parallel on TBB's pool.
#pragma once

#include <string>
#include <vector>

#include "io/status.h"
#include "io/survey.h"

namespace soffit {

enum class BadImagePolicy {
  kFail,  // the first bad image fails the run (the default)
  kSkip,  // bad images are removed from the survey and listed
};

// Parses "fail" / "skip".
Result<BadImagePolicy> ParseBadImagePolicy(const std::string& text);

struct SkippedImage {
  std::string path;    // as written in the manifest
  std::string reason;  // the one-line error that made it bad
};

struct ImageCheckReport {
  int checked = 0;
  std::vector<SkippedImage> skipped;  // under kSkip, in manifest order
};

// Checks every image of `survey`. Under kFail returns the first bad image's error (in manifest
// order). Under kSkip removes bad images from `survey`, and fails only when none are left.
Result<ImageCheckReport> CheckSurveyImages(Survey* survey, BadImagePolicy policy);

// The width and height of an image file from its header; a NotFound/Invalid status naming the
// file when it is missing or unreadable.
Result<std::pair<int, int>> ReadImageSize(const std::filesystem::path& file);

}  // namespace soffit
