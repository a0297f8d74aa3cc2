#include "tools/synth/synth_generator.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>

#include "io/atomic_file.h"
#include "io/progress.h"
#include "io/survey_json.h"
#include "tools/synth/image_file_writer.h"
#include "tools/synth/synth_image_renderer.h"
#include "tools/synth/synth_scene.h"
#include "tools/synth/synth_truth.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;

// Left in every output folder from the start, so a folder whose generation was interrupted
// (no survey.json yet) is still recognised as ours and may be regenerated.
constexpr const char* kMarkerFile = ".soffit-synth";

Status PrepareOutputFolder(const fs::path& dir) {
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) {
      return Status::Invalid(dir.string() + ": exists and is not a folder");
    }
    if (!fs::is_empty(dir, ec)) {
      if (!fs::exists(dir / "survey.json", ec) && !fs::exists(dir / kMarkerFile, ec)) {
        return Status::Invalid(dir.string() +
                               ": folder is not empty and holds no survey.json; refusing to "
                               "write a synthetic survey over it");
      }
      // An earlier survey: replace it whole so no stale image or truth file survives.
      for (const char* part : {"survey.json", "images", "truth"}) {
        fs::remove_all(dir / part, ec);
        if (ec) return Status::IoError((dir / part).string() + ": cannot remove: " + ec.message());
      }
    }
  }
  for (const fs::path& p : {dir, dir / "images", dir / "truth"}) {
    fs::create_directories(p, ec);
    if (ec) return Status::IoError(p.string() + ": cannot create folder: " + ec.message());
  }
  return WriteFileAtomically(dir / kMarkerFile,
                             "Written by soffit synth; survey.json, images/ and truth/ here are "
                             "replaced when it runs again.\n");
}

Status WriteImage(const SynthScene& scene, int index, const fs::path& path) {
  const SynthParams& p = scene.layout.params();
  SynthImageRenderer renderer(scene.layout, *scene.surface, index);
  Result<std::unique_ptr<ImageFileWriter>> writer =
      ImageFileWriter::Open(path, renderer.width(), renderer.height(), 3, p.jpeg_quality);
  if (!writer.ok()) return writer.status();
  ImageFileWriter& w = **writer;
  SOFFIT_RETURN_IF_ERROR(
      renderer.Render([&](int y, const uint8_t* rgb) { return w.WriteRow(y, rgb); }));
  return w.Commit();
}

}  // namespace

Result<SynthSummary> GenerateSynthSurvey(const SynthParams& params, const fs::path& out_dir,
                                         const SynthOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  SOFFIT_RETURN_IF_ERROR(params.Check());
  if (options.threads < 0) return Status::Invalid("--threads: must be 0 (all cores) or more");
  Result<SynthScene> built = BuildSynthScene(params);
  if (!built.ok()) return built.status();
  const SynthScene& scene = *built;
  SOFFIT_RETURN_IF_ERROR(PrepareOutputFolder(out_dir));

  std::optional<tbb::global_control> limit;
  if (options.threads > 0) {
    limit.emplace(tbb::global_control::max_allowed_parallelism, options.threads);
  }
  const int n = static_cast<int>(scene.layout.images().size());
  const bool was_quiet = Progress::quiet();
  if (!options.progress) Progress::SetQuiet(true);
  {
    Progress progress("synth", n, "images");
    std::mutex error_mutex;
    Status first_error;
    std::atomic<bool> failed{false};
    // Grain 1 and the simple partitioner: one image per task, so at most one image's rows
    // are in flight per worker thread.
    tbb::parallel_for(
        tbb::blocked_range<int>(0, n, 1),
        [&](const tbb::blocked_range<int>& range) {
          for (int i = range.begin(); i != range.end(); ++i) {
            if (failed.load()) return;
            Status st = WriteImage(scene, i, out_dir / scene.layout.images()[i].path);
            if (!st.ok()) {
              std::lock_guard lock(error_mutex);
              if (!failed.exchange(true)) first_error = st;
              return;
            }
            progress.Advance();
          }
        },
        tbb::simple_partitioner());
    progress.Finish();
    if (!options.progress) Progress::SetQuiet(was_quiet);
    SOFFIT_RETURN_IF_ERROR(first_error);
  }

  SOFFIT_RETURN_IF_ERROR(WriteSynthTruth(scene, out_dir / "truth"));
  const Survey survey = scene.layout.MakeSurvey(*scene.surface, out_dir / "survey.json");
  SOFFIT_RETURN_IF_ERROR(SaveSurvey(survey, out_dir / "survey.json"));

  SynthSummary s;
  s.images = n;
  s.instants = static_cast<int>(scene.layout.instants().size());
  s.strips = params.strips;
  s.cameras = params.cameras;
  s.canvas_width = scene.layout.canvas().width;
  s.canvas_height = scene.layout.canvas().height;
  s.crack_networks = scene.surface->cracks().network_count();
  s.markers = static_cast<int>(scene.surface->markers().size());
  for (int i = 0; i < n; ++i) {
    if (scene.layout.instant_of(i).blur_px > 0) ++s.blurred_images;
    if (scene.layout.DuplicateOfImage(i) >= 0) ++s.duplicate_images;
    std::error_code ec;
    const auto bytes = fs::file_size(out_dir / scene.layout.images()[i].path, ec);
    if (!ec) s.image_bytes += static_cast<int64_t>(bytes);
  }
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return s;
}

}  // namespace soffit
