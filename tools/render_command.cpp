// soffit render SURVEY alignment.json -o OUT: the aligned survey as one seamless canvas, a
// pyramidal TIFF and/or Deep Zoom, rendered tile by tile in bounded memory
// (tools/render/render_job.h, docs/rendering.md).
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>

#include "engine/align/alignment_json.h"
#include "io/byte_size.h"
#include "io/progress.h"
#include "tools/command_util.h"
#include "tools/commands.h"
#include "tools/output_options.h"
#include "tools/render/render_job.h"

namespace soffit {
namespace {

struct RenderArgs {
  std::string survey;
  std::string alignment;
  std::string output;
  std::string memory = "1GiB";
  std::string interpolation = "bilinear";
  std::string photometric = "auto";
  std::string scratch;
  int threads = 0;
  int tokens = 0;
  int bands = -1;
  std::string seams = "nearest";
  int seam_scale = 0;
  bool no_prefilter = false;
  SurveyInputOptions input;
  OutputOptions out;
};

std::string Bytes(int64_t b) { return FormatBytes(static_cast<double>(b)); }

void RunRender(const RenderArgs& a) {
  RenderJobOptions o;
  o.memory_budget = ValueOrThrow(ParseByteSize(a.memory, "--memory"));
  if (!InterpolationFromName(a.interpolation, &o.interpolation)) {
    throw StatusError(Status::Invalid(
        "--interpolation: expected bilinear, bicubic or lanczos, got \"" + a.interpolation + "\""));
  }
  const Survey survey = LoadSurveyInput(a.survey, a.input);
  Alignment alignment = ValueOrThrow(LoadAlignment(a.alignment));
  ThrowIfError(CheckAlignmentMatchesSurvey(alignment, survey, a.alignment));
  // Every image's header up front, so a missing or broken file fails (or, with
  // --on-bad-image skip, drops out) before any work. A skipped image stays in the survey, so
  // indices still match the alignment, and is rendered as unplaced.
  Survey checked = survey;
  const ImageCheckReport check = CheckImagesOrThrow(&checked, a.input);
  for (const SkippedImage& s : check.skipped) {
    for (AlignedImage& im : alignment.images) {
      if (im.path == s.path && im.placed) {
        im.placed = false;
        im.reason = s.reason;
        std::fprintf(stderr, "soffit: skipping %s: %s\n", s.path.c_str(), s.reason.c_str());
      }
    }
  }
  o.alignment_name = a.alignment;
  o.output = OutputBase(a.output);
  o.out = a.out;
  o.threads = a.threads;
  o.tokens = a.tokens;
  o.scratch_dir = a.scratch;
  o.bands = a.bands;
  o.seams = a.seams;
  o.graph_cut.scale = a.seam_scale;
  o.photometric = a.photometric;
  o.mip_prefilter = !a.no_prefilter;
  const RenderJobReport r = ValueOrThrow(RunRenderJob(survey, alignment, o));

  std::printf(
      "render   %lld x %lld px canvas, %lld tiles of %d px (%lld rendered, %lld empty), "
      "%.1f megapixels/s\n",
      static_cast<long long>(r.canvas_width), static_cast<long long>(r.canvas_height),
      static_cast<long long>(r.tiles), r.tile_size, static_cast<long long>(r.tiles_rendered),
      static_cast<long long>(r.tiles_empty),
      r.canvas_width * r.canvas_height / 1e6 / std::max(r.seconds, 1e-9));
  std::printf(
      "warp     %s, up to %d images per tile%s\n", r.interpolation.c_str(), r.max_layers,
      r.prefilter_fallbacks > 0 ? ", some sources lack MIP levels (aliasing possible)" : "");
  if (r.photometric == "off") {
    std::printf("exposure off\n");
  } else {
    std::printf("exposure %s (%s): %d pairs, %lld points, log-ratio rms %.4f -> %.4f\n",
                r.photometric.c_str(), r.photometric_file.string().c_str(),
                r.photometric_summary.pairs, static_cast<long long>(r.photometric_summary.points),
                r.photometric_summary.rms_before, r.photometric_summary.rms_after);
  }
  if (r.seams == "graphcut") {
    const GraphCutSeamSummary& g = r.graph_cut;
    std::printf(
        "blend    %s, graph-cut seams (cells of %d px, %lld x %lld; %d of %d pairs cut, "
        "%lld relabels, %s of labels, %.2f s)\n",
        r.blender.c_str(), g.scale, static_cast<long long>(g.cells_x),
        static_cast<long long>(g.cells_y), g.pairs_cut, g.pairs,
        static_cast<long long>(g.relabels), Bytes(g.label_bytes).c_str(), g.seconds);
  } else {
    std::printf("blend    %s, nearest-feature seams\n", r.blender.c_str());
  }
  for (const std::string& out : r.outputs) std::printf("wrote    %s\n", out.c_str());
  std::printf(
      "memory   peak RSS %s of --memory %s; image cache peak %s of %s; tile cache peak %s "
      "of %s, spilled %s\n",
      Bytes(r.peak_rss_bytes).c_str(), Bytes(r.plan.base.total).c_str(),
      Bytes(r.image_cache_peak).c_str(), Bytes(r.image_cache_budget).c_str(),
      Bytes(r.tile_cache.peak_bytes).c_str(), Bytes(r.tile_cache.budget_bytes).c_str(),
      Bytes(r.tile_cache.bytes_spilled).c_str());
}

}  // namespace

void AddRenderCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand(
      "render", "Render an aligned survey into one seamless canvas (pyramidal TIFF / Deep Zoom)");
  auto args = std::make_shared<RenderArgs>();
  cmd->add_option("SURVEY", args->survey, "survey.json (or an image folder, as for align)")
      ->required();
  cmd->add_option("ALIGNMENT", args->alignment, "alignment.json written by soffit align")
      ->required();
  cmd->add_option("-o,--output", args->output,
                  "Output base path: writes OUT.tif and/or OUT.dzi, OUT.photometric.json, "
                  "OUT.render.json")
      ->required();
  cmd->add_option("--memory", args->memory, "Memory budget for the whole run, e.g. 512MiB, 4GiB")
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--tiles-in-flight", args->tokens,
                  "Canvas tiles being rendered at once, a memory bound (0: twice the threads)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--interpolation", args->interpolation,
                  "Source resampling: bilinear, bicubic or lanczos")
      ->check(CLI::IsMember({"bilinear", "bicubic", "lanczos"}))
      ->capture_default_str();
  cmd->add_option("--bands", args->bands,
                  "Multi-band blending bands (0: plain; default: from the overlap width)")
      ->check(CLI::Range(0, 10));
  cmd->add_option("--seams", args->seams,
                  "Seam placement: nearest (midway through overlaps) or graphcut (minimum cuts "
                  "on a reduced canvas that avoid cracks, edges and colour differences)")
      ->check(CLI::IsMember({"nearest", "graphcut"}))
      ->capture_default_str();
  cmd->add_option("--seam-scale", args->seam_scale,
                  "Canvas pixels per graph-cut cell, a power of two (0: from the overlap width)")
      ->check(CLI::IsMember({0, 1, 2, 4, 8, 16, 32, 64, 128, 256}));
  cmd->add_option("--photometric", args->photometric,
                  "Exposure and vignetting correction: auto (reuse OUT.photometric.json when it "
                  "matches), estimate, off")
      ->check(CLI::IsMember({"auto", "estimate", "off"}))
      ->capture_default_str();
  cmd->add_flag("--no-prefilter", args->no_prefilter,
                "Sample full-resolution sources even where the canvas is coarser (aliases)");
  cmd->add_option("--scratch", args->scratch,
                  "Folder for spilled tiles (default: the output's folder)");
  AddSurveyInputOptions(cmd, &args->input);
  AddOutputOptions(cmd, &args->out);
  // One tiling for the whole run: the render tile is the TIFF tile.
  cmd->get_option("--tile-size")
      ->description("Render tile and TIFF tile size (a multiple of 16; 256 or 512 usual)");
  cmd->callback([args, exit_code] {
    RunRender(*args);
    *exit_code = 0;
  });
}

}  // namespace soffit
