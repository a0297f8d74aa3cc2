#include "tools/cli.h"
#include "tools/commands.h"

// soffit-cli: the command line with every subcommand, run by `soffit` (tools/launcher.cpp),
// which asks for transparent huge pages for malloc's large blocks (glibc.malloc.hugetlb=1)
// before this file and its libraries are loaded.
int main(int argc, char** argv) {
  return soffit::RunCli(argc, argv, SOFFIT_VERSION,
                        {soffit::AddSynthCommand, soffit::AddInfoCommand, soffit::AddMatchCommand,
                         soffit::AddPyramidCommand, soffit::AddAlignCommand,
                         soffit::AddEvaluateCommand, soffit::AddViewerCommand,
                         soffit::AddMosaicCommand, soffit::AddBlendCommand,
                         soffit::AddCracksCommand, soffit::AddCrackTrainCommand,
                         soffit::AddCrackEvalCommand, soffit::AddRenderCommand});
}
