// soffit info SURVEY: validate a survey (manifest or folder form) and print its summary.
#include <cstdio>
#include <iostream>

#include "io/image_check.h"
#include "io/survey_json.h"
#include "io/survey_summary.h"
#include "tools/command_util.h"
#include "tools/commands.h"

namespace soffit {

void AddInfoCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("info", "Validate a survey and print its summary");
  struct Args {
    std::string input;
    bool json = false;
    bool no_image_check = false;
    SurveyInputOptions survey;
  };
  auto args = std::make_shared<Args>();
  cmd->add_option("SURVEY", args->input, "survey.json, or a folder of ordered images")->required();
  cmd->add_flag("--json", args->json, "Print the summary as JSON on stdout");
  cmd->add_flag("--no-image-check", args->no_image_check,
                "Do not open the image files (validate the manifest only)");
  AddSurveyInputOptions(cmd, &args->survey);

  cmd->callback([args, exit_code] {
    Survey survey = LoadSurveyInput(args->input, args->survey);
    ImageCheckReport check;
    if (!args->no_image_check) check = CheckImagesOrThrow(&survey, args->survey);
    const SurveySummary summary = Summarize(survey);
    if (args->json) {
      nlohmann::json j = SummaryToJson(summary);
      j["survey"] = survey.manifest.string();
      j["name"] = survey.name;
      j["images_checked"] = !args->no_image_check;
      nlohmann::json skipped = nlohmann::json::array();
      for (const auto& s : check.skipped) skipped.push_back({{"path", s.path}, {"reason", s.reason}});
      j["skipped_images"] = skipped;
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << SummaryToText(survey, summary);
      if (args->no_image_check) std::cout << "checked  manifest only (--no-image-check)\n";
      else std::cout << "checked  " << check.checked << " image files\n";
      if (!check.skipped.empty()) {
        std::cout << "skipped  " << check.skipped.size() << " bad image(s):\n";
        for (const auto& s : check.skipped) std::cout << "  " << s.reason << "\n";
      }
    }
    *exit_code = 0;
  });
}

}  // namespace soffit
