// soffit mosaic SURVEY -o OUTDIR: the whole job. Ingest -> select -> match -> align ->
// render/blend -> pyramid writers -> cracks and density -> viewer -> report, with a checkpoint
// per stage so a rerun after a crash or kill -9 redoes only what is missing or stale
// (tools/mosaic/checkpoint.h).
//
// OUTDIR holds: alignment.json (+ store/ with features and matches), mosaic.tif and/or
// mosaic.dzi (+ mosaic.photometric.json, mosaic.render.json), cracks/ (the crack job's layers,
// tools/crack/crack_job.h), viewer/index.html, report.json and report.html, checkpoints.json.
//
// The crack stage reads the rendered mosaic.tif back through the ImageCache, tile by tile, like
// `soffit cracks` on any mosaic: the same code and the same result for the same pixels. So with
// --cracks on the TIFF is always written, even when --format names only dzi.
#include <tbb/info.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "engine/align/alignment_json.h"
#include "io/atomic_file.h"
#include "io/byte_size.h"
#include "io/progress.h"
#include "io/canvas.h"
#include "io/process_memory.h"
#include "engine/crack/crack_density.h"
#include "tools/align_job.h"
#include "tools/command_util.h"
#include "tools/commands.h"
#include "tools/crack/crack_job.h"
#include "tools/crack/default_model.h"
#include "tools/memory_plan.h"
#include "tools/mosaic/checkpoint.h"
#include "tools/mosaic/output_dir.h"
#include "tools/output_options.h"
#include "tools/render/render_job.h"
#include "tools/report/run_report.h"
#include "tools/synth/synth_truth.h"
#include "tools/viewer/viewer_page.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;

// Ends a stage's record: the idle memory handed back (tools/memory_plan.h), then what the
// process still holds, the base the next stage plans on.
void HandBackAfter(StageRecord* stage) {
  HandBackIdleMemory();
  stage->resident_after_bytes = ResidentBytes();
}

// What the process holds beyond the fixed overhead as `stage` plans its caches, said on stderr
// when there is any (RenderJobOptions and CrackJobOptions::carried_bytes).
int64_t CarriedInto(const char* stage) {
  const int64_t carried = ResidentBeyondOverhead();
  if (carried > 0) {
    std::fprintf(stderr, "mosaic: %s: planning the caches beside %s the earlier stages left "
                 "resident\n", stage, FormatBytes(static_cast<double>(carried)).c_str());
  }
  return carried;
}

struct MosaicArgs {
  std::string input;
  std::string output;
  std::string memory = "1GiB";
  SurveyInputOptions survey;
  AlignJobOptions job;
  OutputOptions out;
  std::string cracks = "on";
  std::string crack_model;  // empty: the shipped default
  std::string seams = "nearest";
  int seam_scale = 0;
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
  // Plus the render's tile journal (tools/render/tile_journal.h): level 0 losslessly
  // compressed, about 2 bytes per pixel, until the render completes.
  const double need = pixels * per_pixel * 4.0 / 3.0 * std::max(1, formats) + pixels * 2.0;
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
    // The alignment's lens (a pose-less one estimates it), not the survey's.
    const Camera c = AlignedCamera(a, survey.cameras, im.camera);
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

// The crack figures the report shows: the scalars of crack_stats.json's total, and the
// heatmap's legend.
nlohmann::json ReportCracks(const CrackJobReport& r) {
  const nlohmann::json& total = r.stats["total"];
  nlohmann::json j = nlohmann::json::object();
  j["classifier"] = r.classifier;
  j["mm_per_pixel"] = r.mm_per_pixel;
  j["density_window_mm"] = r.window_mm;
  for (const auto& [key, value] : total.items()) {
    if (value.is_number() && key != "index") j[key] = value;
  }
  j["polylines"] = r.stats.value("polylines", int64_t{0});
  nlohmann::json colours = nlohmann::json::array();
  for (int i = 0; i <= 16; ++i) {
    const std::array<uint8_t, 3> c = Viridis(i / 16.0);
    char hex[8];
    std::snprintf(hex, sizeof hex, "#%02x%02x%02x", c[0], c[1], c[2]);
    colours.push_back(hex);
  }
  char max[64];
  std::snprintf(max, sizeof max, "%.3g%% of the window", 100 * r.density_max);
  j["density_legend"] = {{"colours", colours}, {"min", "0"}, {"max", max}};
  return j;
}

void RunMosaic(const MosaicArgs& args_in) {
  MosaicArgs args = args_in;
  if (args.cracks != "on" && args.cracks != "off") {
    throw StatusError(Status::Invalid("--cracks: '" + args.cracks + "' is not on or off"));
  }
  const bool cracks = args.cracks == "on";
  if (cracks && !args.out.tiff()) args.out.formats += ",tiff";  // the crack stage reads it
  CheckOutputOptions(args.out);
  const int64_t budget = ValueOrThrow(ParseByteSize(args.memory, "--memory"));
  const fs::path dir(args.output);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw StatusError(Status::IoError(dir.string() + ": cannot create output folder: " + ec.message()));
  // An unwritable folder fails now, not after the alignment.
  ThrowIfError(WriteFileAtomically(dir / ".soffit-write-test", "ok\n"));
  fs::remove(dir / ".soffit-write-test", ec);
  const std::unique_ptr<OutputDirLock> lock = ValueOrThrow(OutputDirLock::Acquire(dir));
  for (const fs::path& p : RemoveStaleTemporaries({dir, dir / "cracks"})) {
    std::fprintf(stderr, "mosaic: removed %s, left by an interrupted run\n", p.string().c_str());
  }

  Survey survey = LoadSurveyInput(args.input, args.survey);
  const ImageCheckReport checked = CheckImagesOrThrow(&survey, args.survey);
  for (const SkippedImage& s : checked.skipped) {
    std::fprintf(stderr, "mosaic: skipped bad image %s: %s\n", s.path.c_str(), s.reason.c_str());
  }
  Checkpoints checkpoints(dir);
  checkpoints.Load();
  // What loading the libraries touched and no stage reads again.
  HandBackIdleMemory();
  std::vector<StageRecord> stages;
  nlohmann::json settings = {{"survey", args.input},   {"memory", args.memory},
                             {"threads", args.job.threads}, {"formats", args.out.formats},
                             {"select", args.job.select}, {"align_levels", args.job.levels},
                             {"tile_size", args.out.tile_size}, {"cracks", args.cracks},
                             {"seams", args.seams}};
  // What the alignment depends on (not the output or memory settings).
  const nlohmann::json align_settings = {{"survey", args.input},
                                         {"threads", args.job.threads},
                                         {"select", args.job.select},
                                         {"align_levels", args.job.levels}};

  // Align.
  const uint64_t align_fp = Fingerprint()
                                .Add(SurveyFingerprint(survey))
                                .Add(align_settings.dump())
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
    AlignJobOptions job = args.job;
    job.memory_budget = budget;
    const AlignJobResult result = RunAlignJob(survey, args.input, job, dir / "store");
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
  // Each stage plans the whole budget beside the fixed overhead alone, so the heap the last
  // one freed (the align's matches and solves, the render's decoded tiles and scratch) and the
  // code only it ran go back to the system first instead of staying resident under the next
  // stage's caches (tools/memory_plan.h).
  HandBackAfter(&stages.back());

  // Render.
  const uint64_t render_fp =
      Fingerprint().Add(align_fp).Add(args.out.formats).Add(args.out.compression)
          .Add(static_cast<uint64_t>(args.out.tile_size)).Add(args.out.dzi_format)
          .Add(args.seams).Add(static_cast<uint64_t>(args.seam_scale)).value();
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
    ro.carried_bytes = CarriedInto("render");
    ro.seams = args.seams;
    ro.graph_cut.scale = args.seam_scale;
    // A render killed midway resumes from its journal (deleted when the render completes).
    ro.journal = dir / "mosaic.render-journal";
    ro.journal_fingerprint = render_fp;
    ThrowIfError(checkpoints.Invalidate("render"));
    const RenderJobReport r = ValueOrThrow(RunRenderJob(survey, alignment, ro));
    ThrowIfError(checkpoints.MarkComplete("render", render_fp, render_outputs));
    if (r.tiles_resumed > 0) {
      std::fprintf(stderr, "mosaic: render resumed %lld of %lld tiles from the journal\n",
                   static_cast<long long>(r.tiles_resumed), static_cast<long long>(r.tiles));
    }
  }
  stages.push_back({"render", Since(t), PeakRssBytes(), reused,
                    std::to_string(alignment.canvas.width) + " x " +
                        std::to_string(alignment.canvas.height) + " px"});
  std::fprintf(stderr, "mosaic: render %s\n", reused ? "reused" : "done");
  HandBackAfter(&stages.back());  // as after the align stage

  // Cracks and density, on the rendered TIFF.
  std::optional<CrackJobReport> crack_report;
  if (cracks) {
    CrackJobOptions co;
    co.model = args.crack_model;
    co.memory_budget = budget;
    // What the align and render stages leave resident above the fixed overhead comes off the
    // caches: planned as if it ran alone, the crack stage went over the budget in this process
    // (docs/mosaic.md, "Memory"). As for the render.
    co.carried_bytes = CarriedInto("cracks");
    co.threads = args.job.threads;
    co.scratch = dir / "cracks";
    co.mm_per_pixel = alignment.canvas.gsd_m * 1000;
    co.origin_u_m = alignment.canvas.plane.u_min;
    co.origin_v_m = alignment.canvas.plane.v_min;
    co.tile_size = args.out.tile_size;
    co.dzi = args.out.dzi();
    t = std::chrono::steady_clock::now();
    const fs::path model =
        co.model.empty() ? ValueOrThrow(DefaultCrackModelPath()) : fs::path(co.model);
    const uint64_t crack_fp = Fingerprint()
                                  .Add(render_fp)
                                  .AddFile(model)
                                  .Add(static_cast<uint64_t>(co.tile_size))
                                  .Add(static_cast<uint64_t>(co.dzi))
                                  .value();
    std::vector<std::string> crack_outputs;
    for (const std::string& f : CrackJobOutputs(co)) crack_outputs.push_back("cracks/" + f);
    reused = checkpoints.Complete("cracks", crack_fp);
    if (reused) {
      // The figures for the report come back from crack_stats.json.
      Result<std::string> text = ReadSmallFile(dir / "cracks" / "crack_stats.json");
      nlohmann::json stats =
          text.ok() ? nlohmann::json::parse(*text, nullptr, false) : nlohmann::json();
      if (stats.is_object() && stats.contains("total")) {
        CrackJobReport r;
        r.stats = stats;
        r.classifier = stats.value("classifier", "");
        r.mm_per_pixel = stats.value("mm_per_pixel", 0.0);
        r.window_mm = stats.value("density_window_mm", 0.0);
        r.density_max = stats.value("density_max", 0.0);
        crack_report = std::move(r);
      } else {
        reused = false;
      }
    }
    if (!reused) {
      ThrowIfError(checkpoints.Invalidate("cracks"));
      crack_report = ValueOrThrow(RunCrackJob(dir / "mosaic.tif", dir / "cracks", co));
      ThrowIfError(checkpoints.MarkComplete("cracks", crack_fp, crack_outputs));
    }
    const nlohmann::json& total = crack_report->stats["total"];
    char detail[160];
    std::snprintf(detail, sizeof detail, "%lld cracks, %.2f m of crack, %.3g%% of blocks",
                  static_cast<long long>(total.value("cracks", int64_t{0})),
                  total.value("crack_length_m", 0.0),
                  100 * total.value("crack_block_fraction", 0.0));
    stages.push_back({"cracks", Since(t), PeakRssBytes(), reused, detail});
    HandBackAfter(&stages.back());
    std::fprintf(stderr, "mosaic: cracks %s: %s\n", reused ? "reused" : "done", detail);
  }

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
    if (crack_report) {
      ViewerLayer mask = base;
      mask.id = "cracks";
      mask.label = "Crack mask";
      mask.files_url = "../cracks/cracks_mask_files/";
      mask.format = "png";
      page.layers.push_back(mask);
      ViewerLayer heat = mask;
      heat.id = "density";
      heat.label = "Crack density";
      heat.files_url = "../cracks/crack_heatmap_files/";
      heat.opacity = 0.6;
      heat.visible = false;
      page.layers.push_back(heat);
    }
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
  if (crack_report) {
    report.cracks = ReportCracks(*crack_report);
    if (args.out.dzi()) outputs.push_back({"cracks", "cracks/cracks_mask.dzi"});
    outputs.push_back({"density", "cracks/crack_density.tif"});
    outputs.push_back({"crack stats", "cracks/crack_stats.csv"});
  }
  outputs.push_back({"report", "report.html"});
  outputs.push_back({"alignment", "alignment.json"});
  report.outputs = outputs;
  report.skipped = checked.skipped;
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
  cmd->add_option("--memory", args->memory,
                  "Memory budget for the whole run (e.g. 1GiB): matching, rendering, cracks");
  AddAlignJobOptions(cmd, &args->job);
  AddSurveyInputOptions(cmd, &args->survey);
  AddOutputOptions(cmd, &args->out);
  cmd->add_option("--cracks", args->cracks,
                  "on: find cracks in the mosaic and map their density (reads mosaic.tif, so the "
                  "TIFF is always written); off: skip")
      ->capture_default_str();
  cmd->add_option("--seams", args->seams,
                  "nearest: nearest-feature seams; graphcut: seams cut around structure at low "
                  "resolution (docs/rendering.md)")
      ->check(CLI::IsMember({"nearest", "graphcut"}))
      ->capture_default_str();
  cmd->add_option("--seam-scale", args->seam_scale,
                  "Canvas pixels per graph-cut cell, a power of two (0: from the overlap width)")
      ->check(CLI::IsMember({0, 1, 2, 4, 8, 16, 32, 64, 128, 256}));
  cmd->add_option("--crack-model", args->crack_model,
                  "Crack model (default: the shipped synthetic-trained one)");
  cmd->callback([args, exit_code] {
    RunMosaic(*args);
    *exit_code = 0;
  });
}

}  // namespace soffit
