// The STRUM classifier: an OpenCV ml model that says, from a block's appearance vector
// (block_features.h), whether the block's fitted line lies on a crack. Random forest by
// default (the paper's best, its Table IV); AdaBoost and an RBF support vector machine are
// selectable (its Tables I-V compare all three).
//
// A model file (OpenCV FileStorage YAML; a name ending in .gz is gzip-compressed) holds the
// OpenCV model and everything needed to use it the way it was trained: the feature set, the
// per-feature standardisation (applied for every kind: the SVM needs it, the trees ignore
// it), the block size and percentile the features were computed with, the decision
// threshold, and a free-text provenance (what it was trained on, with which command).
//
// Scores are in [0, 1]: the forest's vote fraction for "crack"; for AdaBoost and the SVM the
// logistic of the raw decision value (oriented so that larger means crack). A block is a
// crack when score >= threshold (0.5 unless the model or the caller says otherwise), or when
// score >= low_threshold and it is linked to such a block through blocks that are (hysteresis,
// crack_detector.h ApplyHysteresis); the model file stores both thresholds.
//
// Training is deterministic for a given seed (OpenCV's global RNG is seeded first; training
// must therefore not run concurrently with other OpenCV-RNG users). Thread safety: a trained
// or loaded classifier is immutable; Score() may be called from any number of threads.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "engine/crack/block_features.h"
#include "engine/crack/crack_metrics.h"
#include "io/status.h"

namespace soffit {

enum class ClassifierKind { kRandomForest, kBoost, kSvm };
const char* ClassifierName(ClassifierKind kind);  // "rf", "boost", "svm"
Result<ClassifierKind> ParseClassifierKind(const std::string& name);

using FeatureVector = std::array<float, kCrackFeatureCount>;

// Labelled block samples. `group` (e.g. the image a block came from) keeps cross-validation
// folds from splitting one image's blocks between training and test.
struct CrackSamples {
  std::vector<FeatureVector> features;
  std::vector<uint8_t> labels;  // 1 crack, 0 not
  std::vector<int32_t> groups;

  size_t size() const { return labels.size(); }
  size_t positives() const;
  void Add(const FeatureVector& f, bool crack, int32_t group);
  void Append(const CrackSamples& other);
};

struct ClassifierOptions {
  ClassifierKind kind = ClassifierKind::kRandomForest;
  FeatureSet features = FeatureSet::kStrum9;
  uint64_t seed = 1;
  // Random forest.
  int rf_trees = 60;
  int rf_max_depth = 14;
  int rf_min_samples = 5;
  // AdaBoost (OpenCV's Real AdaBoost over depth-limited trees).
  int boost_weak_count = 100;
  int boost_max_depth = 2;
  // SVM, RBF kernel on standardised features; gamma 0 means 1 / feature count.
  double svm_c = 2.0;
  double svm_gamma = 0;
  double threshold = 0.5;
  double low_threshold = -1;  // hysteresis; < 0: none (the same as threshold)

  Status Check() const;
};

// What the features were computed with, and where the model came from; kept in the file.
struct CrackModelInfo {
  int block_size = 15;
  double percentile = 0.10;
  std::string provenance;  // free text: data, command, seed
  int64_t training_samples = 0;
  int64_t training_positives = 0;
};

class CrackClassifier {
 public:
  static Result<std::unique_ptr<CrackClassifier>> Train(const CrackSamples& samples,
                                                        const ClassifierOptions& options,
                                                        const CrackModelInfo& info);
  static Result<std::unique_ptr<CrackClassifier>> Load(const std::filesystem::path& path);
  ~CrackClassifier();

  Status Save(const std::filesystem::path& path) const;

  // One score per feature vector (see above) into `scores` (same length).
  void Score(std::span<const FeatureVector> features, std::span<float> scores) const;
  bool IsCrack(float score) const { return score >= threshold_; }

  ClassifierKind kind() const { return options_.kind; }
  FeatureSet feature_set() const { return options_.features; }
  double threshold() const { return threshold_; }
  double low_threshold() const { return low_threshold_ >= 0 ? low_threshold_ : threshold_; }
  const CrackModelInfo& info() const { return info_; }
  const ClassifierOptions& options() const { return options_; }

 private:
  class Impl;
  CrackClassifier();
  std::unique_ptr<Impl> impl_;
  ClassifierOptions options_;
  CrackModelInfo info_;
  double threshold_ = 0.5;
  double low_threshold_ = -1;
};

// k-fold cross-validation with folds made of whole groups (groups shuffled by options.seed,
// then dealt round robin): each fold is scored by a model trained on the other k - 1.
// Returns the confusion counts summed over the folds.
Result<BlockConfusion> CrossValidate(const CrackSamples& samples, const ClassifierOptions& options,
                                     int folds);

// An equal number of crack and non-crack samples: all of the smaller class and a random
// subset (seeded) of the larger one; `ratio` > 1 keeps ratio times as many of the larger.
CrackSamples BalanceSamples(const CrackSamples& samples, uint64_t seed, double ratio = 1.0);

}  // namespace soffit
