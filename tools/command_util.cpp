#include "tools/command_util.h"

#include <filesystem>

#include "io/survey_json.h"

namespace soffit {

void ThrowIfError(const Status& status) {
  if (!status.ok()) throw StatusError(status);
}

void AddSurveyInputOptions(CLI::App* cmd, SurveyInputOptions* options) {
  cmd->add_option("--strips", options->strips,
                  "Folder input: number of strips to cut the sorted images into")
      ->check(CLI::PositiveNumber);
  cmd->add_option(
      "--layout", options->layout_csv,
      "Folder input: CSV of path,strip,order[,camera] giving the strip layout (and which "
      "images share a camera)");
  cmd->add_option("--on-bad-image", options->on_bad_image,
                  "What a missing, unreadable or wrongly sized image does: fail or skip")
      ->check(CLI::IsMember({"fail", "skip"}));
}

Survey LoadSurveyInput(const std::string& input, const SurveyInputOptions& options) {
  std::error_code ec;
  if (std::filesystem::is_directory(input, ec)) {
    return ValueOrThrow(LoadFolderSurvey(input, options.strips, options.layout_csv));
  }
  return ValueOrThrow(LoadSurvey(input));
}

ImageCheckReport CheckImagesOrThrow(Survey* survey, const SurveyInputOptions& options) {
  const BadImagePolicy policy = ValueOrThrow(ParseBadImagePolicy(options.on_bad_image));
  return ValueOrThrow(CheckSurveyImages(survey, policy));
}

}  // namespace soffit
