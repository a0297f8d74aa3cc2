// Pieces every subcommand that reads a survey shares: the options naming the input form and
// the bad-image policy, and loading that turns a failed Status into a StatusError for RunCli.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "io/image_check.h"
#include "io/status.h"
#include "io/survey.h"

namespace soffit {

struct SurveyInputOptions {
  int strips = 1;                 // folder form: cut the sorted images into this many strips
  std::string layout_csv;         // folder form: explicit path,strip,order[,camera] layout
  std::string on_bad_image = "fail";
};

void AddSurveyInputOptions(CLI::App* cmd, SurveyInputOptions* options);

// A survey.json path loads the manifest; a folder loads the folder form (--strips/--layout).
Survey LoadSurveyInput(const std::string& input, const SurveyInputOptions& options);
ImageCheckReport CheckImagesOrThrow(Survey* survey, const SurveyInputOptions& options);

// Throws StatusError unless ok.
void ThrowIfError(const Status& status);
template <typename T>
T ValueOrThrow(Result<T> result) {
  ThrowIfError(result.status());
  return std::move(result).value();
}

}  // namespace soffit
