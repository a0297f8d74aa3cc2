// soffit evaluate --truth DIR alignment.json: how far an alignment of a synthetic survey is
// from the truth (tools/evaluate/registration_error.h, docs/alignment-format.md).
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "engine/align/alignment_json.h"
#include "io/atomic_file.h"
#include "io/status.h"
#include "tools/command_util.h"
#include "tools/commands.h"
#include "tools/evaluate/registration_error.h"
#include "tools/synth/synth_truth.h"

namespace soffit {
namespace {

using J = nlohmann::ordered_json;

struct EvaluateArgs {
  std::string truth;
  std::string alignment;
  bool json = false;
  std::string csv;
  RegistrationOptions options;
};

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.4g", v);
  return buf;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::string CsvNumber(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

std::string ToCsv(const RegistrationReport& r) {
  std::string out = "index,path,strip,order,camera,mean_px,max_px\n";
  for (const ImageError& e : r.per_image) {
    out += std::to_string(e.index) + "," + CsvField(e.path) + "," + std::to_string(e.strip) + "," +
           std::to_string(e.order) + "," + CsvField(e.camera_id) + ",";
    // An unplaced image has no error to give: empty cells, not a zero that reads as perfect.
    out += e.placed ? CsvNumber(e.mean_px) + "," + CsvNumber(e.max_px) + "\n" : ",\n";
  }
  return out;
}

J StatsJson(const ErrorStats& s) {
  return {{"points", s.points},       {"rms_px", s.rms_px}, {"median_px", s.median_px},
          {"p95_px", s.p95_px},       {"max_px", s.max_px}, {"rms_mm", s.rms_mm},
          {"median_mm", s.median_mm}, {"p95_mm", s.p95_mm}, {"max_mm", s.max_mm}};
}

J ToJson(const EvaluateArgs& args, const RegistrationReport& r) {
  J absolute = StatsJson(r.absolute);
  absolute["meaningful"] = r.absolute_meaningful;
  J registration = StatsJson(r.registration);
  registration["gauge"] = {
      {"kind", GaugeKindName(r.gauge.kind)},
      {"rotation_deg", r.gauge.rotation_deg},
      {"scale", r.gauge.scale},
      {"translation_mm", {r.gauge.translation_m.x() * 1000.0, r.gauge.translation_m.y() * 1000.0}}};
  J strips = J::array();
  for (const StripDrift& d : r.strips) {
    strips.push_back(
        {{"strip", d.strip},
         {"images", d.images},
         {"slope_px_per_100_frames", d.defined ? J(d.slope_px_per_100_frames) : J(nullptr)}});
  }
  J unplaced = J::array();
  J per_image = J::array();
  for (const ImageError& e : r.per_image) {
    J j = {{"index", e.index}, {"path", e.path},        {"strip", e.strip},
           {"order", e.order}, {"camera", e.camera_id}, {"placed", e.placed}};
    if (e.placed) {
      j["mean_px"] = e.mean_px;
      j["max_px"] = e.max_px;
      j["absolute_mean_px"] = e.absolute_mean_px;
    } else {
      j["reason"] = e.reason;
      unplaced.push_back({{"index", e.index}, {"path", e.path}, {"reason", e.reason}});
    }
    per_image.push_back(std::move(j));
  }
  return {{"alignment", args.alignment},
          {"truth", args.truth},
          {"posed", r.posed},
          {"grid", r.grid},
          {"truth_gsd_mm", r.truth_gsd_m * 1000.0},
          {"images", {{"total", r.images}, {"placed", r.placed}, {"unplaced", r.unplaced}}},
          {"absolute", absolute},
          {"registration", registration},
          {"drift",
           {{"max_slope_px_per_100_frames",
             r.max_drift_strip >= 0 ? J(r.max_drift_slope_px_per_100_frames) : J(nullptr)},
            {"max_slope_strip", r.max_drift_strip >= 0 ? J(r.max_drift_strip) : J(nullptr)},
            {"strips", strips}}},
          {"unplaced", unplaced},
          {"per_image", per_image}};
}

std::string StatsText(const ErrorStats& s) {
  return "median " + Num(s.median_px) + " px, p95 " + Num(s.p95_px) + " px, max " + Num(s.max_px) +
         " px (rms " + Num(s.rms_px) + " px)";
}

std::string StatsTextMm(const ErrorStats& s) {
  return "median " + Num(s.median_mm) + " mm, p95 " + Num(s.p95_mm) + " mm, max " + Num(s.max_mm) +
         " mm (rms " + Num(s.rms_mm) + " mm)";
}

std::string ToText(const EvaluateArgs& args, const RegistrationReport& r) {
  std::string out;
  out += "alignment     " + args.alignment + (r.posed ? " (posed)" : " (pose-less)") + "\n";
  out += "truth         " + args.truth + " (gsd " + Num(r.truth_gsd_m * 1000.0) + " mm)\n";
  out += "images        " + std::to_string(r.placed) + " of " + std::to_string(r.images) +
         " placed, " + std::to_string(r.unplaced) + " unplaced; " + std::to_string(r.grid) + "x" +
         std::to_string(r.grid) + " points per image\n";
  for (const ImageError& e : r.per_image) {
    if (!e.placed) {
      out += "  unplaced    images[" + std::to_string(e.index) + "] " + e.path + ": " + e.reason +
             "\n";
    }
  }
  out += "absolute      " + StatsText(r.absolute) + "\n";
  out += "              " + StatsTextMm(r.absolute) + "\n";
  if (!r.absolute_meaningful) {
    out +=
        "              (pose-less alignment: its frame is arbitrary, so only the "
        "registration figures mean anything)\n";
  }
  const GaugeFit& g = r.gauge;
  if (g.kind == GaugeKind::kRigid) {
    out += "gauge         rigid (rotation + translation): rotation " + Num(g.rotation_deg) +
           " deg, translation (" + Num(g.translation_m.x() * 1000.0) + ", " +
           Num(g.translation_m.y() * 1000.0) + ") mm\n";
  } else {
    out +=
        "gauge         similarity (scale + rotation + translation, since a pose-less "
        "alignment's scale is arbitrary): scale " +
        Num(g.scale) + ", rotation " + Num(g.rotation_deg) + " deg, translation (" +
        Num(g.translation_m.x() * 1000.0) + ", " + Num(g.translation_m.y() * 1000.0) + ") mm\n";
  }
  out += "registration  " + StatsText(r.registration) + "\n";
  out += "              " + StatsTextMm(r.registration) + "\n";
  for (const StripDrift& d : r.strips) {
    out += "  strip " + std::to_string(d.strip) + "     " +
           (d.defined ? "drift " + Num(d.slope_px_per_100_frames) + " px/100 frames"
                      : std::string("drift undefined")) +
           " over " + std::to_string(d.images) + " placed images\n";
  }
  const ImageError* worst = nullptr;
  for (const ImageError& e : r.per_image) {
    if (e.placed && (worst == nullptr || e.max_px > worst->max_px)) worst = &e;
  }
  if (worst != nullptr) {
    out += "worst image   images[" + std::to_string(worst->index) + "] " + worst->path + ": mean " +
           Num(worst->mean_px) + " px, max " + Num(worst->max_px) + " px\n";
  }
  out += "registration: " + StatsText(r.registration) + " over " +
         std::to_string(r.registration.points) + " points; drift max slope " +
         (r.max_drift_strip >= 0 ? Num(r.max_drift_slope_px_per_100_frames) + " px/100 frames"
                                 : std::string("undefined")) +
         (r.posed ? "" : " (similarity gauge: pose-less alignment)") + "\n";
  return out;
}

void RunEvaluate(const EvaluateArgs& args) {
  ThrowIfError(args.options.Check());
  const SynthTruth truth = ValueOrThrow(LoadSynthTruth(args.truth));
  const Alignment alignment = ValueOrThrow(LoadAlignment(args.alignment));
  Result<RegistrationReport> evaluated = EvaluateRegistration(alignment, truth, args.options);
  if (!evaluated.ok()) {
    throw StatusError(
        Status(evaluated.status().code(), args.alignment + ": " + evaluated.status().message()));
  }
  const RegistrationReport& report = *evaluated;
  if (!args.csv.empty()) ThrowIfError(WriteFileAtomically(args.csv, ToCsv(report)));
  std::cout << (args.json ? ToJson(args, report).dump(2) + "\n" : ToText(args, report));
}

}  // namespace

void AddEvaluateCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand(
      "evaluate", "Measure an alignment of a synthetic survey against its ground truth");
  auto args = std::make_shared<EvaluateArgs>();
  cmd->add_option("--truth", args->truth,
                  "The synthetic survey folder (soffit synth -o DIR), or its truth/ folder")
      ->required();
  cmd->add_option("ALIGNMENT", args->alignment, "alignment.json")->required();
  cmd->add_flag("--json", args->json, "Print the whole evaluation as JSON on stdout");
  cmd->add_option("--csv", args->csv,
                  "Also write one row per image: index,path,strip,order,camera,mean_px,max_px");
  cmd->add_option("--grid", args->options.grid, "Sample an N x N grid over each image")
      ->capture_default_str();
  cmd->callback([args, exit_code] {
    RunEvaluate(*args);
    *exit_code = 0;
  });
}

}  // namespace soffit
