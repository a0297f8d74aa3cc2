#include "tools/cli.h"

#include <cstdio>
#include <exception>
#include <new>
#include <string>

#include <CLI/CLI.hpp>

#include "io/progress.h"
#include "io/status.h"
#include "tools/commands.h"

namespace soffit {
namespace {

int PrintError(const std::string& message, int code) {
  std::fprintf(stderr, "soffit: %s\n", message.c_str());
  return code;
}

}  // namespace

int RunCli(int argc, char** argv, const char* version) {
  CLI::App app{"soffit: seamless, metrically true gigapixel mosaics of bridge soffits, dam faces "
               "and decks, with crack maps, published as pyramidal TIFF and Deep Zoom."};
  app.set_version_flag("--version", std::string("soffit ") + version);
  app.add_flag_callback("-q,--quiet", [] { Progress::SetQuiet(true); }, "No progress output");
  app.require_subcommand(1);
  app.fallthrough();

  int exit_code = 0;
  AddSynthCommand(app, &exit_code);
  AddInfoCommand(app, &exit_code);
  AddMatchCommand(app, &exit_code);
  AddPyramidCommand(app, &exit_code);
  AddAlignCommand(app, &exit_code);
  AddEvaluateCommand(app, &exit_code);
  AddViewerCommand(app, &exit_code);
  AddMosaicCommand(app, &exit_code);
  AddBlendCommand(app, &exit_code);
  AddCracksCommand(app, &exit_code);
  AddCrackTrainCommand(app, &exit_code);
  AddCrackEvalCommand(app, &exit_code);
  AddRenderCommand(app, &exit_code);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // CLI11's own wording already names the option; keep it to one line and exit code 2.
    return PrintError(e.what(), 2);
  } catch (const StatusError& e) {
    return PrintError(e.what(), e.status().is_input_error() ? 2 : 1);
  } catch (const std::bad_alloc&) {
    return PrintError("out of memory (try a smaller --memory budget or fewer --threads)", 1);
  } catch (const std::exception& e) {
    return PrintError(std::string("internal error: ") + e.what(), 1);
  }
  return exit_code;
}

}  // namespace soffit
