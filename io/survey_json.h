// Reading, validating and writing survey.json (docs/survey-format.md), and building a survey
// from a plain folder of ordered images.
//
// Every rejection is one line naming the file, the JSON field path and the fault, e.g.
//   survey.json: images[12].camera: unknown camera id "right2"
// Image files are not opened here (see image_check.h), so loading a manifest of 10,000
// images costs milliseconds. Thread safety: free functions without shared state.
#pragma once

#include <filesystem>
#include <string>

#include "io/status.h"
#include "io/survey.h"

namespace soffit {

// Parses and validates a survey manifest. Image paths are resolved against its folder.
Result<Survey> LoadSurvey(const std::filesystem::path& manifest);
// Parses and validates a manifest held in memory; `name_for_errors` stands in for the file.
Result<Survey> ParseSurvey(const std::string& json_text, const std::filesystem::path& manifest);

// Serialises to the current format version. Paths are written as SurveyImage::path.
std::string SurveyToJson(const Survey& survey);
// Writes via a temporary file and a rename, so a crash never leaves half a manifest.
Status SaveSurvey(const Survey& survey, const std::filesystem::path& manifest);

// The folder form: every image file in `folder` (sorted by name) in capture order.
// Strip layout from `layout_csv` (lines "path,strip,order" or "path,strip,order,camera";
// header optional) when given, otherwise the sorted list is cut into `strips` equal runs.
// Cameras, with intrinsics unknown (fx = fy = 0), are one per camera name when the layout
// has the camera column (the name is the camera's id; its images must share one size), and
// otherwise one per distinct image size. There are no poses and no planes.
Result<Survey> LoadFolderSurvey(const std::filesystem::path& folder, int strips,
                                const std::filesystem::path& layout_csv = {});

// Checks the survey's internal consistency (the validation LoadSurvey applies after parsing):
// ids, strips, unit and orthogonal plane axes, positive sizes, finite numbers.
Status ValidateSurvey(const Survey& survey);

}  // namespace soffit
