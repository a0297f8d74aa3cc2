// soffit cracks MOSAIC -o OUT: STRUM crack detection and crack density on any mosaic (ours or
// anyone's, pyramidal or flat TIFF, or any image OpenImageIO reads), tile by tile in bounded
// memory (docs/cracks.md). The work is tools/crack/crack_job.h, which `soffit mosaic` runs
// too; it lists the files written into the folder OUT.
#include <cstdio>
#include <string>

#include "io/byte_size.h"
#include "tools/command_util.h"
#include "tools/commands.h"
#include "tools/crack/crack_job.h"

namespace soffit {
namespace {

struct CracksArgs {
  std::string input;
  std::string output;
  std::string model;
  std::string memory = "1GiB";
  std::string scratch;
  CrackJobOptions job;
  bool no_dzi = false;
};

void RunCracks(CracksArgs a) {
  a.job.memory_budget = ValueOrThrow(ParseByteSize(a.memory, "--memory"));
  a.job.model = a.model;
  a.job.scratch = a.scratch;
  a.job.dzi = !a.no_dzi;
  const CrackJobReport r = ValueOrThrow(RunCrackJob(a.input, a.output, a.job));
  PrintCrackJobSummary(r, stdout);
  std::printf(
      "wrote    %s/: cracks_mask, crack_density, crack_heatmap (.tif%s), legend, "
      "cracks_canvas.geojson, cracks_surface.geojson, crack_stats.json/.csv\n",
      a.output.c_str(), a.no_dzi ? "" : ", .dzi");
}

}  // namespace

void AddCracksCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand(
      "cracks",
      "Find the cracks in a mosaic and map their density (STRUM classifier), in bounded memory");
  auto a = std::make_shared<CracksArgs>();
  cmd->add_option("MOSAIC", a->input, "Mosaic: pyramidal or flat TIFF, or any image OIIO reads")
      ->required();
  cmd->add_option("-o,--output", a->output, "Output folder")->required();
  cmd->add_option("--model", a->model, "Crack model (default: the shipped synthetic-trained one)");
  cmd->add_option("--memory", a->memory, "Memory budget for the whole run")->capture_default_str();
  cmd->add_option("--threads", a->job.threads, "Worker threads (0: all cores)");
  cmd->add_option("--scratch", a->scratch, "Folder for spilled tiles (default: the output)");
  cmd->add_option("--mm-per-pixel", a->job.mm_per_pixel,
                  "Ground sample distance (default: the TIFF's resolution tags)");
  cmd->add_option("--origin-u", a->job.origin_u_m, "Surface u of canvas pixel (0, 0), metres");
  cmd->add_option("--origin-v", a->job.origin_v_m, "Surface v of canvas pixel (0, 0), metres");
  cmd->add_option("--threshold", a->job.threshold, "Crack score threshold (default: the model's)");
  cmd->add_option("--low-threshold", a->job.low_threshold,
                  "Hysteresis: blocks this sure next to crack blocks are cracks too (default: "
                  "the model's)");
  cmd->add_option("--closing", a->job.closing, "Closing radius of the mask clean-up, px (default 2)");
  cmd->add_option("--min-extent", a->job.min_extent,
                  "Drop mask components shorter than this, px (default 24)");
  cmd->add_option("--window-mm", a->job.window_mm, "Crack density window side, mm")
      ->capture_default_str();
  cmd->add_option("--density-max", a->job.density_max, "Density at the top of the heatmap's scale")
      ->capture_default_str();
  cmd->add_option("--segment-m", a->job.segment_m, "Span segment length of the statistics, metres")
      ->capture_default_str();
  cmd->add_option("--tile-size", a->job.tile_size, "Output tile size, px")->capture_default_str();
  cmd->add_option("--quality", a->job.quality, "JPEG quality of the heatmap TIFF")
      ->capture_default_str();
  cmd->add_flag("--no-dzi", a->no_dzi, "Write no Deep Zoom layers");
  cmd->callback([a, exit_code] {
    RunCracks(*a);
    *exit_code = 0;
  });
}

}  // namespace soffit
