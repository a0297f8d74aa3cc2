// soffit align SURVEY -o alignment.json: match the survey's pairs (engine/match), observe its
// markers and structure lines, solve the hierarchy (engine/align) and write alignment.json
// (docs/alignment.md, docs/alignment-format.md).
#include <filesystem>
#include <memory>
#include <string>

#include "engine/align/alignment_json.h"
#include "io/byte_size.h"
#include "tools/align_job.h"
#include "tools/command_util.h"
#include "tools/commands.h"

namespace soffit {
namespace {

struct AlignArgs {
  std::string input;
  std::string output;
  std::string store;
  std::string memory;
  SurveyInputOptions survey;
  AlignJobOptions job;
};

void RunAlign(const AlignArgs& args_in) {
  AlignArgs args = args_in;
  if (!args.memory.empty()) {
    args.job.memory_budget = ValueOrThrow(ParseByteSize(args.memory, "--memory"));
  }
  Survey survey = LoadSurveyInput(args.input, args.survey);
  CheckImagesOrThrow(&survey, args.survey);
  const std::filesystem::path out(args.output);
  const std::filesystem::path store =
      args.store.empty() ? out.parent_path() / (out.stem().string() + ".store")
                         : std::filesystem::path(args.store);
  const AlignJobResult result = RunAlignJob(survey, args.input, args.job, store);
  ThrowIfError(SaveAlignment(result.alignment, out));
  PrintAlignSummary(result, args.output);
}

}  // namespace

void AddAlignCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<AlignArgs>();
  CLI::App* cmd = app.add_subcommand(
      "align", "Match a survey's images and solve where each lies on the canvas");
  cmd->add_option("survey", args->input, "survey.json, or a folder of images")->required();
  cmd->add_option("-o,--output", args->output, "alignment.json to write")->required();
  cmd->add_option("--store", args->store,
                  "Folder for features and matches, reused by later runs (default: "
                  "OUTPUT's name with .store next to it)");
  cmd->add_option("--memory", args->memory,
                  "Memory budget for matching, e.g. 512MiB (fewer image pyramids and threads "
                  "when small; default: no budget)");
  AddAlignJobOptions(cmd, &args->job);
  AddSurveyInputOptions(cmd, &args->survey);
  cmd->callback([args, exit_code] {
    RunAlign(*args);
    *exit_code = 0;
  });
}

}  // namespace soffit
