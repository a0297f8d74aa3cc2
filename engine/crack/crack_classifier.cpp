#include "engine/crack/crack_classifier.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/ml.hpp>
#include <random>
#include <set>

#include "engine/check.h"

namespace soffit {
namespace {

constexpr const char* kModelFormat = "soffit-crack-model";
constexpr int kModelVersion = 1;

cv::Ptr<cv::ml::StatModel> MakeModel(const ClassifierOptions& o, int dims) {
  switch (o.kind) {
    case ClassifierKind::kRandomForest: {
      cv::Ptr<cv::ml::RTrees> rf = cv::ml::RTrees::create();
      rf->setMaxDepth(o.rf_max_depth);
      rf->setMinSampleCount(o.rf_min_samples);
      rf->setRegressionAccuracy(0);
      rf->setUseSurrogates(false);
      rf->setMaxCategories(2);
      rf->setCalculateVarImportance(false);
      rf->setActiveVarCount(0);  // sqrt(feature count), Breiman's default
      rf->setTermCriteria(cv::TermCriteria(cv::TermCriteria::MAX_ITER, o.rf_trees, 0));
      return rf;
    }
    case ClassifierKind::kBoost: {
      cv::Ptr<cv::ml::Boost> b = cv::ml::Boost::create();
      b->setBoostType(cv::ml::Boost::REAL);
      b->setWeakCount(o.boost_weak_count);
      b->setMaxDepth(o.boost_max_depth);
      b->setUseSurrogates(false);
      b->setWeightTrimRate(0);  // trimming can empty a node on small sets (tree.cpp sumw)
      return b;
    }
    case ClassifierKind::kSvm: {
      cv::Ptr<cv::ml::SVM> s = cv::ml::SVM::create();
      s->setType(cv::ml::SVM::C_SVC);
      s->setKernel(cv::ml::SVM::RBF);
      s->setC(o.svm_c);
      s->setGamma(o.svm_gamma > 0 ? o.svm_gamma : 1.0 / dims);
      s->setTermCriteria(
          cv::TermCriteria(cv::TermCriteria::MAX_ITER + cv::TermCriteria::EPS, 20000, 1e-4));
      return s;
    }
  }
  return {};
}

cv::Ptr<cv::ml::StatModel> EmptyModel(ClassifierKind kind) {
  switch (kind) {
    case ClassifierKind::kRandomForest:
      return cv::ml::RTrees::create();
    case ClassifierKind::kBoost:
      return cv::ml::Boost::create();
    case ClassifierKind::kSvm:
      return cv::ml::SVM::create();
  }
  return {};
}

}  // namespace

class CrackClassifier::Impl {
 public:
  cv::Ptr<cv::ml::StatModel> model;
  std::vector<int> feature_index;
  cv::Mat mean, inv_scale;  // 1 x dims, CV_32F
  float raw_sign = 1;       // boost and svm: orientation of the raw output

  cv::Mat Matrix(std::span<const FeatureVector> features) const {
    const int dims = static_cast<int>(feature_index.size());
    cv::Mat x(static_cast<int>(features.size()), dims, CV_32F);
    for (int i = 0; i < x.rows; ++i) {
      float* r = x.ptr<float>(i);
      for (int d = 0; d < dims; ++d) {
        r[d] = (features[i][feature_index[d]] - mean.at<float>(d)) * inv_scale.at<float>(d);
      }
    }
    return x;
  }

  // Raw scores: forest vote fractions, or raw decision values.
  void Raw(ClassifierKind kind, const cv::Mat& x, std::span<float> out) const {
    if (x.rows == 0) return;
    if (kind == ClassifierKind::kRandomForest) {
      cv::Mat votes;
      static_cast<const cv::ml::RTrees*>(model.get())->getVotes(x, votes, 0);
      // Row 0 holds the class labels; column order follows them.
      int crack_col = 1;
      for (int c = 0; c < votes.cols; ++c) {
        if (votes.at<int>(0, c) == 1) crack_col = c;
      }
      for (int i = 0; i < x.rows; ++i) {
        int total = 0;
        for (int c = 0; c < votes.cols; ++c) total += votes.at<int>(i + 1, c);
        out[i] = total > 0 ? static_cast<float>(votes.at<int>(i + 1, crack_col)) / total : 0.f;
      }
      return;
    }
    // Boost needs PREDICT_SUM as well, or RAW_OUTPUT returns the class label.
    const int flags = kind == ClassifierKind::kBoost
                          ? static_cast<int>(cv::ml::StatModel::RAW_OUTPUT) |
                                static_cast<int>(cv::ml::DTrees::PREDICT_SUM)
                          : static_cast<int>(cv::ml::StatModel::RAW_OUTPUT);
    cv::Mat raw;
    model->predict(x, raw, flags);
    for (int i = 0; i < x.rows; ++i) out[i] = raw.at<float>(i);
  }
};

const char* ClassifierName(ClassifierKind kind) {
  switch (kind) {
    case ClassifierKind::kRandomForest:
      return "rf";
    case ClassifierKind::kBoost:
      return "boost";
    case ClassifierKind::kSvm:
      return "svm";
  }
  return "?";
}

Result<ClassifierKind> ParseClassifierKind(const std::string& name) {
  if (name == "rf") return ClassifierKind::kRandomForest;
  if (name == "boost") return ClassifierKind::kBoost;
  if (name == "svm") return ClassifierKind::kSvm;
  return Status::Invalid("--classifier: '" + name + "' is not rf, boost or svm");
}

size_t CrackSamples::positives() const {
  return static_cast<size_t>(std::count(labels.begin(), labels.end(), uint8_t{1}));
}

void CrackSamples::Add(const FeatureVector& f, bool crack, int32_t group) {
  features.push_back(f);
  labels.push_back(crack ? 1 : 0);
  groups.push_back(group);
}

void CrackSamples::Append(const CrackSamples& o) {
  features.insert(features.end(), o.features.begin(), o.features.end());
  labels.insert(labels.end(), o.labels.begin(), o.labels.end());
  groups.insert(groups.end(), o.groups.begin(), o.groups.end());
}

Status ClassifierOptions::Check() const {
  if (rf_trees < 1 || rf_max_depth < 1 || rf_min_samples < 1) {
    return Status::Invalid("random forest: trees, depth and minimum samples must be positive");
  }
  if (boost_weak_count < 1 || boost_max_depth < 1) {
    return Status::Invalid("boost: weak count and depth must be positive");
  }
  if (!(svm_c > 0) || svm_gamma < 0) return Status::Invalid("svm: C must be positive");
  if (!(threshold > 0 && threshold < 1)) {
    return Status::Invalid("threshold: must lie in (0, 1)");
  }
  if (low_threshold >= 0 && !(low_threshold > 0 && low_threshold <= threshold)) {
    return Status::Invalid("low threshold: must lie in (0, threshold]");
  }
  return Status::Ok();
}

CrackClassifier::CrackClassifier() : impl_(std::make_unique<Impl>()) {}
CrackClassifier::~CrackClassifier() = default;

Result<std::unique_ptr<CrackClassifier>> CrackClassifier::Train(const CrackSamples& samples,
                                                                const ClassifierOptions& options,
                                                                const CrackModelInfo& info) {
  SOFFIT_RETURN_IF_ERROR(options.Check());
  const size_t pos = samples.positives();
  if (pos == 0 || pos == samples.size()) {
    return Status::Invalid("training: need both crack and non-crack samples (have " +
                           std::to_string(pos) + " crack of " + std::to_string(samples.size()) +
                           ")");
  }
  std::unique_ptr<CrackClassifier> c(new CrackClassifier());
  c->options_ = options;
  c->info_ = info;
  c->info_.training_samples = static_cast<int64_t>(samples.size());
  c->info_.training_positives = static_cast<int64_t>(pos);
  c->threshold_ = options.threshold;
  c->low_threshold_ = options.low_threshold;
  Impl& m = *c->impl_;
  m.feature_index = FeatureIndices(options.features);
  const int dims = static_cast<int>(m.feature_index.size());

  // Standardisation from the training samples.
  m.mean = cv::Mat::zeros(1, dims, CV_32F);
  m.inv_scale = cv::Mat::ones(1, dims, CV_32F);
  for (int d = 0; d < dims; ++d) {
    double s = 0, ss = 0;
    for (const FeatureVector& f : samples.features) s += f[m.feature_index[d]];
    const double mean = s / samples.size();
    for (const FeatureVector& f : samples.features) {
      ss += (f[m.feature_index[d]] - mean) * (f[m.feature_index[d]] - mean);
    }
    const double sd = std::sqrt(ss / samples.size());
    m.mean.at<float>(d) = static_cast<float>(mean);
    m.inv_scale.at<float>(d) = static_cast<float>(sd > 1e-6 ? 1.0 / sd : 1.0);
  }
  const cv::Mat x = m.Matrix(samples.features);
  cv::Mat y(static_cast<int>(samples.size()), 1, CV_32S);
  for (int i = 0; i < y.rows; ++i) y.at<int>(i) = samples.labels[i];

  try {
    cv::theRNG().state = options.seed ? options.seed : 1;
    m.model = MakeModel(options, dims);
    cv::Ptr<cv::ml::TrainData> data = cv::ml::TrainData::create(x, cv::ml::ROW_SAMPLE, y);
    if (!m.model->train(data)) return Status::Internal("training: OpenCV ml refused the data");
    if (options.kind != ClassifierKind::kRandomForest) {
      // Orient the raw output so that larger means crack: its mean over the crack samples
      // against its mean over the others.
      std::vector<float> raw(x.rows);
      m.Raw(options.kind, x, raw);
      double sum_crack = 0, sum_other = 0;
      int n_crack = 0, n_other = 0;
      for (int i = 0; i < x.rows; ++i) {
        if (samples.labels[i]) {
          sum_crack += raw[i];
          ++n_crack;
        } else {
          sum_other += raw[i];
          ++n_other;
        }
      }
      const double mc = n_crack ? sum_crack / n_crack : 0, mo = n_other ? sum_other / n_other : 0;
      m.raw_sign = mc >= mo ? 1.f : -1.f;
    }
  } catch (const cv::Exception& e) {
    return Status::Internal(std::string("training: ") + e.what());
  }
  return c;
}

void CrackClassifier::Score(std::span<const FeatureVector> features,
                            std::span<float> scores) const {
  SOFFIT_CHECK(features.size() == scores.size(), "Score: sizes differ");
  if (features.empty()) return;
  const cv::Mat x = impl_->Matrix(features);
  impl_->Raw(options_.kind, x, scores);
  if (options_.kind != ClassifierKind::kRandomForest) {
    const float k = options_.kind == ClassifierKind::kBoost ? 2.f : 1.f;
    for (float& s : scores) s = 1.f / (1.f + std::exp(-k * impl_->raw_sign * s));
  }
}

Status CrackClassifier::Save(const std::filesystem::path& path) const {
  // Written under a temporary name with the same extension (FileStorage picks the encoding,
  // gzip included, from it), then renamed: a model file on disk is always whole.
  const std::filesystem::path tmp =
      path.parent_path() / (".tmp-" + std::to_string(::getpid()) + "-" + path.filename().string());
  try {
    cv::FileStorage fs(tmp.string(), cv::FileStorage::WRITE);
    if (!fs.isOpened()) return Status::IoError(path.string() + ": cannot write model file");
    fs << "format" << kModelFormat;
    fs << "version" << kModelVersion;
    fs << "classifier" << ClassifierName(options_.kind);
    fs << "feature_set" << FeatureSetName(options_.features);
    fs << "features"
       << "[";
    for (int f : impl_->feature_index) fs << CrackFeatureName(f);
    fs << "]";
    fs << "block_size" << info_.block_size;
    fs << "percentile" << info_.percentile;
    fs << "threshold" << threshold_;
    fs << "low_threshold" << low_threshold();
    fs << "raw_sign" << impl_->raw_sign;
    fs << "feature_mean" << impl_->mean;
    fs << "feature_inv_scale" << impl_->inv_scale;
    fs << "provenance" << info_.provenance;
    fs << "training_samples" << static_cast<double>(info_.training_samples);
    fs << "training_positives" << static_cast<double>(info_.training_positives);
    fs << "model"
       << "{";
    impl_->model->write(fs);
    fs << "}";
    fs.release();
  } catch (const cv::Exception& e) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    return Status::IoError(path.string() + ": cannot write model file: " + e.what());
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    return Status::IoError(path.string() + ": cannot write model file: " + ec.message());
  }
  return Status::Ok();
}

Result<std::unique_ptr<CrackClassifier>> CrackClassifier::Load(const std::filesystem::path& path) {
  const std::string where = path.string() + ": ";
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    return Status::NotFound(where + "model file does not exist");
  }
  std::unique_ptr<CrackClassifier> c(new CrackClassifier());
  Impl& m = *c->impl_;
  try {
    cv::FileStorage fs(path.string(), cv::FileStorage::READ);
    if (!fs.isOpened()) return Status::Invalid(where + "cannot read model file");
    if (static_cast<std::string>(fs["format"]) != kModelFormat) {
      return Status::Invalid(where + "not a soffit crack model (format is not " +
                             std::string(kModelFormat) + ")");
    }
    if (static_cast<int>(fs["version"]) != kModelVersion) {
      return Status::Invalid(where + "version: unsupported crack model version");
    }
    Result<ClassifierKind> kind = ParseClassifierKind(static_cast<std::string>(fs["classifier"]));
    if (!kind.ok()) return Status::Invalid(where + "classifier: unknown kind");
    Result<FeatureSet> set = ParseFeatureSet(static_cast<std::string>(fs["feature_set"]));
    if (!set.ok()) return Status::Invalid(where + set.status().message());
    c->options_.kind = *kind;
    c->options_.features = *set;
    c->info_.block_size = static_cast<int>(fs["block_size"]);
    c->info_.percentile = static_cast<double>(fs["percentile"]);
    c->threshold_ = static_cast<double>(fs["threshold"]);
    c->options_.threshold = c->threshold_;
    c->low_threshold_ =
        fs["low_threshold"].empty() ? -1.0 : static_cast<double>(fs["low_threshold"]);
    c->options_.low_threshold = c->low_threshold_;
    m.raw_sign = static_cast<float>(fs["raw_sign"]);
    fs["feature_mean"] >> m.mean;
    fs["feature_inv_scale"] >> m.inv_scale;
    c->info_.provenance = static_cast<std::string>(fs["provenance"]);
    c->info_.training_samples = static_cast<int64_t>(static_cast<double>(fs["training_samples"]));
    c->info_.training_positives =
        static_cast<int64_t>(static_cast<double>(fs["training_positives"]));
    m.feature_index = FeatureIndices(*set);
    if (m.mean.cols != static_cast<int>(m.feature_index.size()) ||
        m.inv_scale.cols != m.mean.cols || m.mean.type() != CV_32F) {
      return Status::Invalid(where + "feature_mean: does not match the feature set");
    }
    m.model = EmptyModel(*kind);
    m.model->read(fs["model"]);
    if (!m.model->isTrained()) return Status::Invalid(where + "model: no trained model inside");
  } catch (const cv::Exception& e) {
    return Status::Invalid(where + "cannot read model file: " + e.what());
  }
  return c;
}

Result<BlockConfusion> CrossValidate(const CrackSamples& samples, const ClassifierOptions& options,
                                     int folds) {
  SOFFIT_CHECK(folds >= 2, "cross-validation needs at least 2 folds");
  std::vector<int32_t> groups(samples.groups.begin(), samples.groups.end());
  std::sort(groups.begin(), groups.end());
  groups.erase(std::unique(groups.begin(), groups.end()), groups.end());
  if (static_cast<int>(groups.size()) < folds) {
    return Status::Invalid("cross-validation: " + std::to_string(groups.size()) +
                           " images are fewer than " + std::to_string(folds) + " folds");
  }
  std::mt19937_64 rng(options.seed);
  std::shuffle(groups.begin(), groups.end(), rng);
  std::map<int32_t, int> fold_of;
  for (size_t i = 0; i < groups.size(); ++i) fold_of[groups[i]] = static_cast<int>(i % folds);

  BlockConfusion total;
  for (int k = 0; k < folds; ++k) {
    CrackSamples train, test;
    for (size_t i = 0; i < samples.size(); ++i) {
      CrackSamples& to = fold_of[samples.groups[i]] == k ? test : train;
      to.Add(samples.features[i], samples.labels[i] != 0, samples.groups[i]);
    }
    Result<std::unique_ptr<CrackClassifier>> model =
        CrackClassifier::Train(train, options, CrackModelInfo{});
    if (!model.ok()) return model.status();
    std::vector<float> scores(test.size());
    (*model)->Score(test.features, scores);
    for (size_t i = 0; i < test.size(); ++i) {
      total.Add(test.labels[i] != 0, (*model)->IsCrack(scores[i]));
    }
  }
  return total;
}

CrackSamples BalanceSamples(const CrackSamples& samples, uint64_t seed, double ratio) {
  std::vector<size_t> pos, neg;
  for (size_t i = 0; i < samples.size(); ++i) (samples.labels[i] ? pos : neg).push_back(i);
  std::vector<size_t>& larger = pos.size() > neg.size() ? pos : neg;
  const size_t smaller = std::min(pos.size(), neg.size());
  const size_t keep = std::min(larger.size(), static_cast<size_t>(std::llround(smaller * ratio)));
  std::mt19937_64 rng(seed);
  std::shuffle(larger.begin(), larger.end(), rng);
  larger.resize(keep);
  std::vector<size_t> all;
  all.insert(all.end(), pos.begin(), pos.end());
  all.insert(all.end(), neg.begin(), neg.end());
  std::sort(all.begin(), all.end());
  CrackSamples out;
  for (size_t i : all) out.Add(samples.features[i], samples.labels[i] != 0, samples.groups[i]);
  return out;
}

}  // namespace soffit
