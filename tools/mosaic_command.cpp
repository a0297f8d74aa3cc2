// soffit mosaic SURVEY -o OUTDIR: the whole job. Ingest -> select -> match -> align ->
// render/blend -> pyramid writers -> viewer -> report, with a checkpoint per stage so a rerun
// after a crash or kill -9 redoes only what is missing or stale (tools/mosaic/checkpoint.h).
//
// OUTDIR holds: alignment.json (+ store/ with features and matches), mosaic.tif and/or
// mosaic.dzi (+ mosaic.photometric.json, mosaic.render.json), viewer/index.html,
// report.json and report.html, checkpoints.json.
#include <tbb/info.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "engine/align/alignment_json.h"
#include "io/atomic_file.h"
#include "io/byte_size.h"
#include "io/progress.h"
#include "io/canvas.h"
#include "tools/align_job.h"
#include "tools/command_util.h"
#include "tools/commands.h"
#include "tools/mosaic/checkpoint.h"
#include "tools/output_options.h"
#include "tools/render/render_job.h"
#include "tools/report/run_report.h"
#include "tools/synth/synth_truth.h"
#include "tools/viewer/viewer_page.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;

struct MosaicArgs {
  std::string input;
  std::string output;
  std::string memory = "1GiB";
  SurveyInputOptions survey;
  AlignJobOptions job;
  OutputOptions out;
};

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// A rough upper bound of what the outputs take on disk: JPEG pyramids average well under a
// byte per pixel, lossless ones up to three; the pyramid adds a third; spilled tiles up to
// the tile cache again. Checked before rendering so a full disk fails in seconds, not hours.
void CheckDiskSpace(const fs::path& dir, const Alignment& a, const OutputOptions& out) {
  const double pixels = static_cast<double>(a.canvas.width) * static_cast<double>(a.canvas.height);
  const double per_pixel = out.compression == "jpeg" ? 0.5 : 3.0;
  int formats = 0;
  if (out.formats.find("tiff") != std::string::npos) ++formats;
  if (out.formats.find("dzi") != std::string::npos) ++formats;
  const double need = pixels * per_pixel * 4.0 / 3.0 * std::max(1, formats);
  std::error_code ec;
  const fs::space_info space = fs::space(dir, ec);
  if (!ec && static_cast<double>(space.available) < need) {
    throw StatusError(Status::IoError(
        dir.string() + ": not enough disk space for the outputs: about " + FormatBytes(need) +
        " needed, " + FormatBytes(static_cast<double>(space.available)) + " free"));
  }
}

std::vector<ViewerFootprint> Footprints(const Survey& survey, const Alignment& a) {
  std::vector<ViewerFootprint> out;
  for (const AlignedImage& im : a.images) {
    if (!im.placed) continue;
    const Camera& c = survey.cameras[im.camera];
    ViewerFootprint f{im.index, im.strip, im.path, {}};
    for (int k = 0; k < 4; ++k) {
      for (int s = 0; s < 4; ++s) {
        const double t = s / 4.0;
        const Eigen::Vector2d p = k == 0 ? Eigen::Vector2d(t * (c.width - 1), 0)
                                  : k == 1 ? Eigen::Vector2d(c.width - 1, t * (c.height - 1))
                                  : k == 2 ? Eigen::Vector2d((1 - t) * (c.width - 1), c.height - 1)
                                           : Eigen::Vector2d(0, (1 - t) * (c.height - 1));
        f.polygon.push_back(ApplyHomography(im.canvas_from_image, c.UndistortPixel(p)));
      }
    }
    out.push_back(std::move(f));
  }
  return out;
}

void RunMosaic(const MosaicArgs& args) {
  CheckOutputOptions(args.out);
  const int64_t budget = ValueOrThrow(ParseByteSize(args.memory, "--memory"));
  const fs::path dir(args.output);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw StatusError(Status::IoError(dir.string() + ": cannot create output folder: " + ec.message()));
  // An unwritable folder fails now, not after the alignment.
  ThrowIfError(WriteFileAtomically(dir / ".soffit-write-test", "ok\n"));
  fs::remove(dir / ".soffit-write-test", ec);

  Survey survey = LoadSurveyInput(args.input, args.survey);
  const ImageCheckReport checked = CheckImagesOrThrow(&survey, args.survey);
  Checkpoints checkpoints(dir);
  checkpoints.Load();
  std::vector<StageRecord> stages;
  nlohmann::json settings = {{"survey", args.input},   {"memory", args.memory},
                             {"threads", args.job.threads}, {"formats", args.out.formats},
                             {"select", args.job.select}, {"align_levels", args.job.levels},
                             {"tile_size", args.out.tile_size}};

  // Align.
  const uint64_t align_fp = Fingerprint()
                                .Add(SurveyFingerprint(survey))
                                .Add(settings.dump())
                                .Add(std::to_string(args.job.no_lines) +
                                     std::to_string(args.job.no_markers) +
                                     std::to_string(args.job.no_loop_closures))
                                .value();
  auto t = std::chrono::steady_clock::now();
  Alignment alignment;
  bool reused = false;
  if (checkpoints.Complete("align", align_fp)) {
    Result<Alignment> loaded = LoadAlignment(dir / "alignment.json");
    if (loaded.ok()) {
      alignment = std::move(loaded).value();
      reused = true;
    }
  }
  if (!reused) {
    const AlignJobResult result = RunAlignJob(survey, args.input, args.job, dir / "store");
    alignment = result.alignment;
    ThrowIfError(SaveAlignment(alignment, dir / "alignment.json"));
    ThrowIfError(checkpoints.MarkComplete("align", align_fp, {"alignment.json"}));
  }
  int placed = 0;
  for (const AlignedImage& im : alignment.images) placed += im.placed;
  stages.push_back({"align", Since(t), PeakRssBytes(), reused,
                    std::to_string(placed) + " of " + std::to_string(alignment.images.size()) +
                        " images placed"});
  std::fprintf(stderr, "mosaic: align %s: %d of %zu images placed\n", reused ? "reused" : "done",
               placed, alignment.images.size());

  // Render.
  const uint64_t render_fp =
      Fingerprint().Add(align_fp).Add(args.out.formats).Add(args.out.compression)
          .Add(static_cast<uint64_t>(args.out.tile_size)).Add(args.out.dzi_format).value();
  std::vector<std::string> render_outputs;
  if (args.out.tiff()) render_outputs.push_back("mosaic.tif");
  if (args.out.dzi()) render_outputs.push_back("mosaic.dzi");
  t = std::chrono::steady_clock::now();
  reused = checkpoints.Complete("render", render_fp);
  if (!reused) {
    CheckDiskSpace(dir, alignment, args.out);
    RenderJobOptions ro;
    ro.alignment_name = (dir / "alignment.json").string();
    ro.output = dir / "mosaic";
    ro.out = args.out;
    ro.threads = args.job.threads;
    ro.memory_budget = budget;
    ThrowIfError(checkpoints.Invalidate("render"));
    const RenderJobReport r = ValueOrThrow(RunRenderJob(survey, alignment, ro));
    ThrowIfError(checkpoints.MarkComplete("render", render_fp, render_outputs));
  }
  stages.push_back({"render", Since(t), PeakRssBytes(), reused,
                    std::to_string(alignment.canvas.width) + " x " +
                        std::to_string(alignment.canvas.height) + " px"});
  std::fprintf(stderr, "mosaic: render %s\n", reused ? "reused" : "done");

  // Viewer.
  std::vector<std::pair<std::string, std::string>> outputs;
  for (const std::string& o : render_outputs) outputs.push_back({o, o});
  if (args.out.dzi()) {
    ViewerPage page;
    page.title = survey.name;
    page.gsd_mm = alignment.canvas.gsd_m * 1000;
    page.u_min_m = alignment.canvas.plane.u_min;
    page.v_min_m = alignment.canvas.plane.v_min;
    ViewerLayer base;
    base.id = "mosaic";
    base.label = "Mosaic";
    base.files_url = "../mosaic_files/";
    base.width = alignment.canvas.width;
    base.height = alignment.canvas.height;
    base.tile_size = args.out.dzi_tile_size;
    base.overlap = args.out.dzi_overlap;
    base.format = args.out.dzi_format == "png" ? "png" : "jpeg";
    page.layers.push_back(base);
    page.footprints = Footprints(survey, alignment);
    Result<fs::path> osd = FindOpenSeadragon();
    if (osd.ok()) {
      ThrowIfError(WriteViewer(page, dir / "viewer", *osd));
      outputs.push_back({"viewer", "viewer/index.html"});
    } else {
      std::fprintf(stderr, "mosaic: no viewer written: %s\n", osd.status().message().c_str());
    }
  }

  // Report, with the ground truth when the survey is a synthetic one.
  RunReport report;
  report.title = survey.name;
  report.settings = settings;
  report.survey = &survey;
  report.alignment = &alignment;
  if (survey.manifest.has_parent_path()) {
    const fs::path truth = survey.manifest.parent_path() / "truth" / "truth.json";
    if (fs::exists(truth, ec)) {
      Result<SynthTruth> st = LoadSynthTruth(truth);
      if (st.ok()) {
        Result<RegistrationReport> rr = EvaluateRegistration(alignment, *st, RegistrationOptions{});
        if (rr.ok()) report.truth = std::move(rr).value();
      }
    }
  }
  report.stages = stages;
  outputs.push_back({"report", "report.html"});
  outputs.push_back({"alignment", "alignment.json"});
  report.outputs = outputs;
  (void)checked;
  ThrowIfError(WriteReport(report, dir));

  for (const auto& [what, path] : outputs) {
    std::printf("%-10s %s\n", what.c_str(), (dir / path).string().c_str());
  }
}

}  // namespace

void AddMosaicCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<MosaicArgs>();
  CLI::App* cmd = app.add_subcommand(
      "mosaic", "The whole job: align, render and blend, publish the pyramids, viewer and report");
  cmd->add_option("survey", args->input, "survey.json, or a folder of images")->required();
  cmd->add_option("-o,--output", args->output, "Output folder")->required();
  cmd->add_option("--memory", args->memory, "Memory budget for rendering (e.g. 1GiB)");
  AddAlignJobOptions(cmd, &args->job);
  AddSurveyInputOptions(cmd, &args->survey);
  AddOutputOptions(cmd, &args->out);
  cmd->callback([args, exit_code] {
    RunMosaic(*args);
    *exit_code = 0;
  });
}

}  // namespace soffit
