#include "tools/cli.h"

#include <malloc.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <new>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>

#include "io/progress.h"
#include "io/status.h"

namespace soffit {
namespace {

int PrintError(const std::string& message, int code) {
  std::fprintf(stderr, "soffit: %s\n", message.c_str());
  return code;
}

// glibc's malloc, set before any thread allocates (docs/mosaic.md, "Memory"). glibc's own
// tunables, when the user sets them, win (it is how these were measured).
void SetMallocOptions() {
  // Buffers above 4 MiB (decoded frames, image pyramids: tens of megabytes, allocated and freed
  // by TBB workers) get mappings of their own, returned to the system when freed. The default
  // threshold rises to 32 MiB after the first large free, after which such buffers stay in the
  // heap; a fixed threshold also turns that adjustment off. Not lower: at 1 MiB every
  // OpenImageIO cache tile of a 3000-pixel-wide JPEG (a 256-row band, 2.3 MB) and OpenCV's
  // per-pair images were mapped, faulted in page by page and unmapped again, a fifth of the
  // demo render's CPU in the kernel. (soffit blend sets its own, tools/blend_command.cpp.)
  if (std::getenv("MALLOC_MMAP_THRESHOLD_") == nullptr) mallopt(M_MMAP_THRESHOLD, 4 << 20);
  // One heap per four cores rather than glibc's up to eight per core: a block freed on another
  // thread than the one that allocated it goes back to its own heap's free lists, so with a
  // heap per thread each keeps its own freed bands, and together they keep more than the
  // caches hold. With one heap per four cores they are reused by whichever thread asks next.
  if (std::getenv("MALLOC_ARENA_MAX") == nullptr) {
    mallopt(M_ARENA_MAX, std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / 4));
  }
}

}  // namespace

int RunCli(int argc, char** argv, const char* version,
           std::initializer_list<AddCommandFn> commands) {
  SetMallocOptions();
  CLI::App app{"soffit: seamless, metrically true gigapixel mosaics of bridge soffits, dam faces "
               "and decks, with crack maps, published as pyramidal TIFF and Deep Zoom."};
  app.set_version_flag("--version", std::string("soffit ") + version);
  app.add_flag_callback("-q,--quiet", [] { Progress::SetQuiet(true); }, "No progress output");
  app.require_subcommand(1);
  app.fallthrough();

  int exit_code = 0;
  for (const AddCommandFn add : commands) add(app, &exit_code);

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
