// soffit crack-train: trains the STRUM block classifier (docs/cracks.md) on labelled images
// (--images/--masks) or on synthetic crack patches the project generates itself (--synth),
// prints tenfold cross-validated accuracy, sensitivity and precision per classifier, and
// writes the model file.
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "engine/crack/crack_classifier.h"
#include "io/progress.h"
#include "tools/command_util.h"
#include "tools/commands.h"
#include "tools/crack/crack_dataset.h"
#include "tools/crack/synth_crack_patches.h"

namespace soffit {
namespace {

struct CrackTrainArgs {
  std::string images, masks;
  int synth = 0;
  uint64_t seed = 1;
  std::string save_patches;
  std::string output;
  std::string classifier = "rf";
  std::string cv_classifiers = "rf,boost,svm";
  std::string features = "strum9";
  std::string block_size = "15";  // pixels, or "7.5mm" with --mm-per-pixel
  double mm_per_pixel = 0;
  int folds = 10;
  std::string exclude_fold;
  double negative_ratio = 1.0;
  int trees = 0;
  int max_depth = 0;
  double threshold = 0.5;
  double low_threshold = -1;
  int threads = 0;
  bool json = false;
  std::string command_line;
};

std::vector<ClassifierKind> ParseKinds(const std::string& list) {
  std::vector<ClassifierKind> kinds;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    kinds.push_back(ValueOrThrow(ParseClassifierKind(item)));
  }
  return kinds;
}

// --block-size: "15" or "15px" in pixels, or "7.5mm" in millimetres at --mm-per-pixel (the
// training images' ground sample distance), rounded to the nearest odd pixel count so the
// block has a centre pixel, as the paper's 15 x 15 does.
int BlockSizePixels(const std::string& text, double mm_per_pixel) {
  auto fail = [&](const std::string& why) {
    return StatusError(Status::Invalid("--block-size: \"" + text + "\" " + why));
  };
  std::string number = text;
  bool mm = false;
  if (number.size() > 2 && number.compare(number.size() - 2, 2, "mm") == 0) {
    mm = true;
    number.resize(number.size() - 2);
  } else if (number.size() > 2 && number.compare(number.size() - 2, 2, "px") == 0) {
    number.resize(number.size() - 2);
  }
  char* end = nullptr;
  const double v = std::strtod(number.c_str(), &end);
  if (number.empty() || end != number.c_str() + number.size() || !(v > 0)) {
    throw fail("is not a positive size (pixels, or millimetres as e.g. 7.5mm)");
  }
  if (!mm) {
    if (v != std::floor(v)) throw fail("is not a whole number of pixels");
    return static_cast<int>(v);
  }
  if (!(mm_per_pixel > 0)) {
    throw fail("is in millimetres: give the training images' ground sample distance with "
               "--mm-per-pixel");
  }
  const int px = 2 * static_cast<int>(std::lround((v / mm_per_pixel - 1) / 2)) + 1;
  return std::max(px, 1);
}

std::string Percent(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f%%", 100 * v);
  return buf;
}

void RunCrackTrain(const CrackTrainArgs& a) {
  const int threads = a.threads > 0 ? a.threads : tbb::info::default_concurrency();
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  const bool from_folder = !a.images.empty() || !a.masks.empty();
  if (from_folder == (a.synth > 0)) {
    throw StatusError(
        Status::Invalid("crack-train: give either --images and --masks, or --synth N (not both)"));
  }
  if (from_folder && (a.images.empty() || a.masks.empty())) {
    throw StatusError(Status::Invalid("crack-train: --images and --masks go together"));
  }
  ClassifierOptions copts;
  copts.kind = ValueOrThrow(ParseClassifierKind(a.classifier));
  copts.features = ValueOrThrow(ParseFeatureSet(a.features));
  copts.seed = a.seed;
  if (a.trees > 0) copts.rf_trees = a.trees;
  if (a.max_depth > 0) copts.rf_max_depth = a.max_depth;
  copts.threshold = a.threshold;
  copts.low_threshold = a.low_threshold;
  ThrowIfError(copts.Check());
  const std::vector<ClassifierKind> cv_kinds = ParseKinds(a.cv_classifiers);

  CrackSampleOptions sopts;
  const int block_size = BlockSizePixels(a.block_size, a.mm_per_pixel);
  sopts.features.block_size = block_size;
  ThrowIfError(sopts.features.Check());

  const auto start = std::chrono::steady_clock::now();
  DatasetSamples data;
  std::string source;
  if (from_folder) {
    const LabelledFolder folder = ValueOrThrow(FindLabelledImages(a.images, a.masks));
    const FoldSelection fold = ValueOrThrow(ParseFold(a.exclude_fold, "--exclude-fold", true));
    const std::vector<LabelledImage> images = SelectFold(folder.images, fold);
    Progress progress("crack-train: features", static_cast<int64_t>(images.size()), "images");
    data = ValueOrThrow(CollectFolderSamples(images, sopts));
    progress.Advance(static_cast<int64_t>(images.size()));
    progress.Finish();
    source = std::to_string(images.size()) + " labelled images from " + a.images +
             (fold.index >= 0 ? " (fold " + a.exclude_fold + " left out)" : "");
  } else {
    SynthPatchOptions popts;
    popts.count = a.synth;
    popts.seed = a.seed;
    popts.save_dir = a.save_patches;
    data = ValueOrThrow(CollectSynthSamples(popts, sopts));
    source = std::to_string(a.synth) + " synthetic crack patches (soffit synth surfaces, seed " +
             std::to_string(a.seed) + ")";
  }
  const CrackSamples balanced = BalanceSamples(data.samples, a.seed, a.negative_ratio);

  nlohmann::json report;
  report["source"] = source;
  report["blocks"] = {{"background", data.label_counts[0]},
                      {"crack", data.label_counts[1]},
                      {"ambiguous", data.label_counts[2]}};
  report["samples"] = {{"total", balanced.size()}, {"crack", balanced.positives()}};
  report["features"] = FeatureSetName(copts.features);
  report["block_size"] = block_size;
  if (!a.json) {
    std::printf("crack-train  %s\n", source.c_str());
    std::printf("blocks       %lld crack, %lld background, %lld ambiguous (left out)\n",
                static_cast<long long>(data.label_counts[1]),
                static_cast<long long>(data.label_counts[0]),
                static_cast<long long>(data.label_counts[2]));
    std::printf("samples      %zu balanced (%zu crack), features %s, block %d px\n",
                balanced.size(), balanced.positives(), FeatureSetName(copts.features),
                block_size);
  }

  if (a.folds >= 2 && !cv_kinds.empty()) {
    if (!a.json) {
      std::printf("cross-validation, %d folds by image:\n", a.folds);
      std::printf("  classifier  accuracy  sensitivity  precision\n");
    }
    Progress progress("crack-train: cross-validation", static_cast<int64_t>(cv_kinds.size()),
                      "classifiers");
    for (ClassifierKind kind : cv_kinds) {
      ClassifierOptions o = copts;
      o.kind = kind;
      const BlockConfusion c = ValueOrThrow(CrossValidate(balanced, o, a.folds));
      progress.Advance();
      report["cross_validation"][ClassifierName(kind)] = c.ToJson();
      if (!a.json) {
        std::printf("  %-10s  %8s  %11.3f  %9.3f\n", ClassifierName(kind),
                    Percent(c.accuracy()).c_str(), c.sensitivity(), c.precision());
      }
    }
    progress.Finish();
    report["cross_validation"]["folds"] = a.folds;
  }

  if (!a.output.empty()) {
    CrackModelInfo info;
    info.block_size = block_size;
    info.percentile = sopts.features.percentile;
    info.provenance = source + "; trained by: " + a.command_line;
    std::unique_ptr<CrackClassifier> model =
        ValueOrThrow(CrackClassifier::Train(balanced, copts, info));
    ThrowIfError(model->Save(a.output));
    std::error_code ec;
    const auto bytes = std::filesystem::file_size(a.output, ec);
    report["model"] = {
        {"path", a.output}, {"classifier", ClassifierName(copts.kind)}, {"bytes", ec ? 0 : bytes}};
    if (!a.json) {
      std::printf("model        %s -> %s (%s)\n", ClassifierName(copts.kind), a.output.c_str(),
                  FormatBytes(static_cast<double>(ec ? 0 : bytes)).c_str());
    }
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  report["seconds"] = seconds;
  if (a.json)
    std::printf("%s\n", report.dump(2).c_str());
  else
    std::printf("done in %s\n", FormatDuration(seconds).c_str());
}

}  // namespace

void AddCrackTrainCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand(
      "crack-train",
      "Train the STRUM crack classifier on labelled images or on synthetic crack patches, with "
      "tenfold cross-validation");
  auto a = std::make_shared<CrackTrainArgs>();
  cmd->add_option("--images", a->images, "Folder of images");
  cmd->add_option("--masks", a->masks, "Folder of crack masks, same file names (non-zero = crack)");
  cmd->add_option("--synth", a->synth,
                  "Train on N synthetic crack patches instead (soffit synth surfaces)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--seed", a->seed, "Seed of the patches, the balancing, folds and forest")
      ->capture_default_str();
  cmd->add_option("--save-patches", a->save_patches,
                  "With --synth: also write the patches and masks into this folder");
  cmd->add_option("-o,--output", a->output, "Model file to write (.yml, or .yml.gz compressed)");
  cmd->add_option("--classifier", a->classifier, "Model to write: rf, boost or svm")
      ->capture_default_str();
  cmd->add_option("--cv", a->cv_classifiers,
                  "Classifiers to cross-validate, comma-separated (empty: none)")
      ->capture_default_str();
  cmd->add_option("--features", a->features, "strum9 (the paper's 9x1 vector) or all10")
      ->capture_default_str();
  cmd->add_option("--block-size", a->block_size,
                  "Block side: pixels (15, 15px) or millimetres (7.5mm, needs --mm-per-pixel)")
      ->capture_default_str();
  cmd->add_option("--mm-per-pixel", a->mm_per_pixel,
                  "Ground sample distance of the training images, for --block-size in mm");
  cmd->add_option("--folds", a->folds, "Cross-validation folds (0: none)")->capture_default_str();
  cmd->add_option("--exclude-fold", a->exclude_fold,
                  "i/N: leave out the images of fold i of N (name order), for a held-out test");
  cmd->add_option("--negative-ratio", a->negative_ratio,
                  "Background samples per crack sample after balancing")
      ->capture_default_str();
  cmd->add_option("--trees", a->trees, "Random forest trees (0: default, 60)");
  cmd->add_option("--max-depth", a->max_depth, "Tree depth of the random forest (0: default, 14)");
  cmd->add_option("--threshold", a->threshold,
                  "Decision threshold stored in the model (cross-validation uses it too)")
      ->capture_default_str();
  cmd->add_option("--low-threshold", a->low_threshold,
                  "Hysteresis threshold stored in the model (default: none)");
  cmd->add_option("--threads", a->threads, "Worker threads (0: all cores)");
  cmd->add_flag("--json", a->json, "Print the report as JSON");
  cmd->callback([a, exit_code, cmd] {
    a->command_line = "soffit crack-train";
    for (const CLI::Option* opt : cmd->get_options()) {
      if (opt->count() == 0 || opt->get_lnames().empty() || opt->get_lnames()[0] == "help")
        continue;
      a->command_line += " --" + opt->get_lnames()[0];
      if (opt->get_items_expected_max() > 0) {
        const std::string v = opt->as<std::string>();
        a->command_line += v.empty() ? " \"\"" : " " + v;
      }
    }
    RunCrackTrain(*a);
    *exit_code = 0;
  });
}

}  // namespace soffit
