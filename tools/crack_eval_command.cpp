// soffit crack-eval: scores a crack model (the shipped default without --model) on labelled
// images: block-level accuracy, sensitivity and precision, and pixel-level precision, recall
// and F1, strict and with a pixel tolerance (docs/cracks.md).
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#include <cstdio>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "engine/crack/crack_classifier.h"
#include "engine/crack/crack_training.h"
#include "io/progress.h"
#include "tools/command_util.h"
#include "tools/commands.h"
#include "tools/crack/default_model.h"
#include "tools/crack/labelled_images.h"

namespace soffit {
namespace {

struct CrackEvalArgs {
  std::string model;
  std::string images, masks;
  std::string fold;
  double threshold = -1;
  double low_threshold = -1;
  double tolerance = 2;
  int closing = -1;
  int min_extent = -1;
  std::string save_masks;
  int threads = 0;
  bool json = false;
};

void PrintPixels(const char* label, const PixelScore& s) {
  std::printf("  %-9s precision %.3f  recall %.3f  F1 %.3f\n", label, s.precision(), s.recall(),
              s.f1());
}

void RunCrackEval(const CrackEvalArgs& a) {
  const int threads = a.threads > 0 ? a.threads : tbb::info::default_concurrency();
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  const std::filesystem::path model_path =
      a.model.empty() ? ValueOrThrow(DefaultCrackModelPath()) : std::filesystem::path(a.model);
  std::unique_ptr<CrackClassifier> model = ValueOrThrow(CrackClassifier::Load(model_path));

  const LabelledFolder folder = ValueOrThrow(FindLabelledImages(a.images, a.masks));
  const FoldSelection fold = ValueOrThrow(ParseFold(a.fold, "--fold", false));
  const std::vector<LabelledImage> images = SelectFold(folder.images, fold);

  CrackDetectOptions o;
  o.features.block_size = model->info().block_size;
  o.features.percentile = model->info().percentile;
  o.threshold = a.threshold;
  o.low_threshold = a.low_threshold;
  if (a.closing >= 0) o.mask.closing_radius_px = a.closing;
  if (a.min_extent >= 0) o.mask.min_component_px = a.min_extent;
  ThrowIfError(o.features.Check());
  ThrowIfError(o.mask.Check());
  if (!a.save_masks.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.save_masks, ec);
    if (ec) throw StatusError(Status::IoError(a.save_masks + ": cannot create: " + ec.message()));
  }

  std::vector<ImageCrackScore> scores(images.size());
  std::mutex error_mutex;
  Status error;
  Progress progress("crack-eval", static_cast<int64_t>(images.size()), "images");
  tbb::parallel_for(size_t{0}, images.size(), [&](size_t i) {
    Result<GreyImage8> grey = ReadGreyImage(images[i].image);
    Result<GreyImage8> mask = grey.ok() ? ReadMaskImage(images[i].mask, grey->width, grey->height)
                                        : Result<GreyImage8>(grey.status());
    Status s = mask.status();
    if (s.ok()) {
      std::vector<uint8_t> detected;
      scores[i] = EvaluateImage(grey->pixels.data(), mask->pixels.data(), grey->width, grey->height,
                                *model, o, BlockLabelOptions{}, a.tolerance,
                                a.save_masks.empty() ? nullptr : &detected);
      if (!a.save_masks.empty()) {
        GreyImage8 out{grey->width, grey->height, std::move(detected)};
        s = WriteGreyImage(std::filesystem::path(a.save_masks) / (images[i].name + ".png"), out);
      }
    }
    if (!s.ok()) {
      std::lock_guard lock(error_mutex);
      if (error.ok()) error = s;
    }
    progress.Advance();
  });
  progress.Finish();
  ThrowIfError(error);

  ImageCrackScore total;
  for (const ImageCrackScore& s : scores) {
    total.blocks += s.blocks;
    total.ambiguous_blocks += s.ambiguous_blocks;
    total.strict += s.strict;
    total.tolerant += s.tolerant;
  }
  nlohmann::json j;
  j["model"] = model_path.string();
  j["classifier"] = ClassifierName(model->kind());
  j["provenance"] = model->info().provenance;
  j["images"] = images.size();
  j["fold"] = a.fold;
  j["threshold"] = o.high(*model);
  j["low_threshold"] = o.low(*model);
  j["blocks"] = total.blocks.ToJson();
  j["blocks"]["ambiguous_left_out"] = total.ambiguous_blocks;
  j["pixels"]["strict"] = total.strict.ToJson();
  j["pixels"]["tolerance_px"] = a.tolerance;
  j["pixels"]["tolerant"] = total.tolerant.ToJson();
  if (a.json) {
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  std::printf("crack-eval  %s (%s, thresholds %.2f/%.2f), %zu images%s\n",
              model_path.string().c_str(), ClassifierName(model->kind()), o.high(*model),
              o.low(*model), images.size(),
              fold.index >= 0 ? (" (fold " + a.fold + ")").c_str() : "");
  const BlockConfusion& b = total.blocks;
  std::printf("blocks      %lld crack, %lld background (%lld ambiguous left out)\n",
              static_cast<long long>(b.tp + b.fn), static_cast<long long>(b.tn + b.fp),
              static_cast<long long>(total.ambiguous_blocks));
  std::printf(
      "  accuracy %.1f%%  sensitivity %.3f  precision %.3f  specificity %.3f  "
      "balanced accuracy %.1f%%\n",
      100 * b.accuracy(), b.sensitivity(), b.precision(), b.specificity(),
      100 * b.balanced_accuracy());
  std::printf("pixels\n");
  PrintPixels("strict", total.strict);
  const std::string tol = std::to_string(static_cast<int>(a.tolerance)) + " px";
  PrintPixels(tol.c_str(), total.tolerant);
}

}  // namespace

void AddCrackEvalCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand(
      "crack-eval", "Score a crack model on labelled images: block and pixel precision/recall");
  auto a = std::make_shared<CrackEvalArgs>();
  cmd->add_option("--model", a->model, "Model file (default: the shipped synthetic-trained one)");
  cmd->add_option("--images", a->images, "Folder of images")->required();
  cmd->add_option("--masks", a->masks, "Folder of truth masks, same names (non-zero = crack)")
      ->required();
  cmd->add_option("--fold", a->fold, "i/N: only the images of fold i of N (name order)");
  cmd->add_option("--threshold", a->threshold, "Crack score threshold (default: the model's)");
  cmd->add_option("--low-threshold", a->low_threshold,
                  "Hysteresis: blocks this sure next to crack blocks are cracks too (default: "
                  "the model's)");
  cmd->add_option("--tolerance", a->tolerance, "Pixel tolerance of the tolerant score")
      ->capture_default_str();
  cmd->add_option("--closing", a->closing, "Closing radius of the mask clean-up, px (default 2)");
  cmd->add_option("--min-extent", a->min_extent,
                  "Drop mask components shorter than this, px (default 24)");
  cmd->add_option("--save-masks", a->save_masks, "Write the detected masks into this folder");
  cmd->add_option("--threads", a->threads, "Worker threads (0: all cores)");
  cmd->add_flag("--json", a->json, "Print the scores as JSON");
  cmd->callback([a, exit_code] {
    RunCrackEval(*a);
    *exit_code = 0;
  });
}

}  // namespace soffit
