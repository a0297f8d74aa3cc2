// `soffit synth`: generates a synthetic survey with full ground truth
// (docs/synthetic-survey.md). A preset gives every value; any flag given overrides it.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "io/progress.h"
#include "io/status.h"
#include "tools/commands.h"
#include "tools/synth/synth_generator.h"
#include "tools/synth/synth_params.h"

namespace soffit {
namespace {

struct SynthFlags {
  std::string preset = "tiny";
  std::string output;
  int threads = 0;
  SynthParams given;  // values of the override flags; only those actually given are used
  // Copies each given flag's value into a preset's parameters.
  std::vector<std::pair<CLI::Option*, void (*)(const SynthParams&, SynthParams*)>> overrides;
};

template <auto Member>
void Bind(CLI::App* cmd, SynthFlags* flags, const std::string& name, const std::string& help) {
  CLI::Option* opt = cmd->add_option(name, flags->given.*Member, help);
  flags->overrides.emplace_back(
      opt, [](const SynthParams& from, SynthParams* to) { to->*Member = from.*Member; });
}

void Run(const SynthFlags& flags, int* exit_code) {
  Result<SynthParams> preset = SynthPreset(flags.preset);
  if (!preset.ok()) throw StatusError(preset.status());
  SynthParams params = *preset;
  for (const auto& [opt, copy] : flags.overrides) {
    if (opt->count() > 0) copy(flags.given, &params);
  }
  const Status check = params.Check();
  if (!check.ok()) throw StatusError(check);

  SynthOptions options;
  options.threads = flags.threads;
  Result<SynthSummary> r = GenerateSynthSurvey(params, flags.output, options);
  if (!r.ok()) throw StatusError(r.status());
  const SynthSummary& s = *r;
  const double gigapixels = static_cast<double>(s.canvas_width) * s.canvas_height / 1e9;
  std::printf(
      "soffit synth: %d images (%d strips, %d rig instants, %d cameras; %d blurred, %d "
      "near-duplicates), %s\n",
      s.images, s.strips, s.instants, s.cameras, s.blurred_images, s.duplicate_images,
      FormatBytes(static_cast<double>(s.image_bytes)).c_str());
  std::printf(
      "  canvas %lld x %lld px = %.3f gigapixels at %.3g mm/px; %d crack networks, "
      "%d markers\n",
      static_cast<long long>(s.canvas_width), static_cast<long long>(s.canvas_height), gigapixels,
      params.gsd_mm, s.crack_networks, s.markers);
  std::printf("  wrote %s (survey.json, images/, truth/) in %s\n", flags.output.c_str(),
              FormatDuration(s.seconds).c_str());
  *exit_code = 0;
}

}  // namespace

void AddSynthCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand(
      "synth",
      "Generate a synthetic bridge survey with ground truth: DIR/survey.json, DIR/images/, "
      "DIR/truth/. A preset sets every value; flags override it.");
  auto flags = std::make_shared<SynthFlags>();
  cmd->add_option("--preset", flags->preset,
                  "tiny (12+ small images), demo (~100 images), large (1,000+)")
      ->capture_default_str();
  cmd->add_option("-o,--output", flags->output,
                  "Output folder (created; an earlier survey in it is replaced)")
      ->required();
  cmd->add_option("--threads", flags->threads, "Worker threads (0 = all cores)")
      ->capture_default_str();
  SynthFlags* f = flags.get();
  Bind<&SynthParams::seed>(cmd, f, "--seed", "Random seed: same seed, same bytes");
  Bind<&SynthParams::strips>(cmd, f, "--strips", "Strips along the span");
  Bind<&SynthParams::frames>(cmd, f, "--frames", "Rig instants per strip (before near-duplicates)");
  Bind<&SynthParams::cameras>(cmd, f, "--cameras", "Cameras on the rig, side by side");
  Bind<&SynthParams::width>(cmd, f, "--width", "Image width, pixels");
  Bind<&SynthParams::height>(cmd, f, "--height", "Image height, pixels");
  Bind<&SynthParams::gsd_mm>(cmd, f, "--gsd-mm", "Ground sample distance of images and canvas, mm");
  Bind<&SynthParams::hfov_deg>(cmd, f, "--hfov-deg", "Horizontal field of view, degrees");
  Bind<&SynthParams::overlap>(cmd, f, "--overlap", "Overlap of consecutive frames (area fraction)");
  Bind<&SynthParams::side_overlap>(cmd, f, "--side-overlap",
                                   "Overlap of neighbouring cameras and strips");
  Bind<&SynthParams::k1>(cmd, f, "--k1", "Radial distortion k1");
  Bind<&SynthParams::k2>(cmd, f, "--k2", "Radial distortion k2");
  Bind<&SynthParams::duplicates>(cmd, f, "--duplicates", "Near-duplicate rig instants");
  Bind<&SynthParams::blurred>(cmd, f, "--blurred", "Motion-blurred rig instants");
  Bind<&SynthParams::exposure_drift>(cmd, f, "--exposure-drift", "Sigma of the log exposure gain");
  Bind<&SynthParams::white_balance_drift>(cmd, f, "--white-balance-drift",
                                          "Sigma of white balance");
  Bind<&SynthParams::vignetting>(cmd, f, "--vignetting", "Brightness lost at the corners");
  Bind<&SynthParams::sensor_noise>(cmd, f, "--sensor-noise", "Sensor noise scale (0 = none)");
  Bind<&SynthParams::jitter_along>(cmd, f, "--jitter-along",
                                   "Along-track spacing jitter, of the step");
  Bind<&SynthParams::pose_wobble_m>(cmd, f, "--pose-wobble-m", "True path deviation, metres");
  Bind<&SynthParams::pose_wobble_deg>(cmd, f, "--pose-wobble-deg",
                                      "True attitude deviation, degrees");
  Bind<&SynthParams::rough_sigma_along_m>(cmd, f, "--rough-sigma-along-m",
                                          "Rough-pose sigma along track");
  Bind<&SynthParams::rough_sigma_across_m>(cmd, f, "--rough-sigma-across-m",
                                           "Rough-pose sigma across");
  Bind<&SynthParams::rough_sigma_up_m>(cmd, f, "--rough-sigma-up-m", "Rough-pose sigma up");
  Bind<&SynthParams::rough_sigma_deg>(cmd, f, "--rough-sigma-deg", "Rough-pose attitude sigma");
  Bind<&SynthParams::crack_density>(cmd, f, "--crack-density", "Crack networks per square metre");
  Bind<&SynthParams::min_cracks>(cmd, f, "--min-cracks", "At least this many crack networks");
  Bind<&SynthParams::marker_spacing_m>(cmd, f, "--marker-spacing-m", "Marker grid spacing, metres");
  Bind<&SynthParams::marker_diameter_m>(cmd, f, "--marker-diameter-m", "Marker diameter, metres");
  Bind<&SynthParams::bevels>(cmd, f, "--bevels", "Chamfered structure edges along the span");
  Bind<&SynthParams::board_width_m>(cmd, f, "--board-width-m", "Formwork board width, metres");
  Bind<&SynthParams::format>(cmd, f, "--format", "Image format: jpg or png");
  Bind<&SynthParams::jpeg_quality>(cmd, f, "--jpeg-quality", "JPEG quality, 1-100");
  cmd->callback([flags, exit_code] { Run(*flags, exit_code); });
}

}  // namespace soffit
