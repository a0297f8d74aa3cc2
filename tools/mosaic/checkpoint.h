// Stage checkpoints of `soffit mosaic`: what a finished stage produced and from what, so a
// rerun (after a crash, a kill -9, or a changed input) redoes exactly the stages whose inputs
// changed or whose outputs are missing, and reuses the rest.
//
// OUTDIR/checkpoints.json maps each stage to the fingerprint of its inputs and the files it
// wrote. A stage's fingerprint hashes everything its result depends on: the upstream stage's
// fingerprint, its own options, and for the first stage the survey manifest's bytes and every
// image file's path, size and modification time. A stage is complete only once its outputs
// are renamed into place (they are written under temporary names) and its entry is saved, so
// an interrupted stage is simply redone.
//
// Thread safety: one Checkpoints per OUTDIR, used from one thread.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "io/status.h"
#include "io/survey.h"

namespace soffit {

// FNV-1a over bytes, chained: Fingerprint(x).Add(y)... .
class Fingerprint {
 public:
  Fingerprint& Add(const std::string& bytes);
  Fingerprint& Add(uint64_t value);
  // A file as its path, size and modification time (0 for what cannot be read).
  Fingerprint& AddFile(const std::filesystem::path& path);
  uint64_t value() const { return hash_; }
  std::string hex() const;

 private:
  uint64_t hash_ = 1469598103934665603ull;
};

// The survey as the first stage sees it: the manifest's bytes (or the folder listing) and
// each image's path, size and modification time.
uint64_t SurveyFingerprint(const Survey& survey);

class Checkpoints {
 public:
  explicit Checkpoints(std::filesystem::path out_dir);
  // Reads OUTDIR/checkpoints.json if there is one; a missing or unreadable file means no
  // stage is complete (never an error: the stages are simply redone).
  void Load();

  // True when `stage` completed with this fingerprint and all its outputs still exist.
  bool Complete(const std::string& stage, uint64_t fingerprint) const;
  // Records `stage` as complete (outputs relative to OUTDIR) and saves the file atomically.
  Status MarkComplete(const std::string& stage, uint64_t fingerprint,
                      const std::vector<std::string>& outputs);
  // Forgets `stage` (before redoing it), and saves.
  Status Invalidate(const std::string& stage);

 private:
  Status Save() const;
  struct Entry {
    uint64_t fingerprint = 0;
    std::vector<std::string> outputs;
  };
  std::filesystem::path dir_;
  std::map<std::string, Entry> stages_;
};

}  // namespace soffit
