// Registration of the subcommands. Each Add*Command adds one subcommand to `app`; when the
// subcommand runs, it stores its process exit code in `*exit_code` (0 on success) or throws
// soffit::StatusError.
#pragma once

#include <CLI/CLI.hpp>

namespace soffit {

void AddSynthCommand(CLI::App& app, int* exit_code);
void AddInfoCommand(CLI::App& app, int* exit_code);
void AddMatchCommand(CLI::App& app, int* exit_code);
void AddPyramidCommand(CLI::App& app, int* exit_code);
void AddAlignCommand(CLI::App& app, int* exit_code);
void AddEvaluateCommand(CLI::App& app, int* exit_code);
void AddViewerCommand(CLI::App& app, int* exit_code);
void AddMosaicCommand(CLI::App& app, int* exit_code);
void AddBlendCommand(CLI::App& app, int* exit_code);
void AddCracksCommand(CLI::App& app, int* exit_code);
void AddCrackTrainCommand(CLI::App& app, int* exit_code);
void AddCrackEvalCommand(CLI::App& app, int* exit_code);
void AddRenderCommand(CLI::App& app, int* exit_code);

}  // namespace soffit
