#include "tools/mosaic/checkpoint.h"

#include <cstdio>
#include <system_error>

#include <nlohmann/json.hpp>

#include "io/atomic_file.h"

namespace soffit {

namespace fs = std::filesystem;

Fingerprint& Fingerprint::Add(const std::string& bytes) {
  for (unsigned char c : bytes) {
    hash_ ^= c;
    hash_ *= 1099511628211ull;
  }
  return Add(static_cast<uint64_t>(bytes.size()));
}

Fingerprint& Fingerprint::Add(uint64_t value) {
  for (int i = 0; i < 8; ++i) {
    hash_ ^= (value >> (8 * i)) & 0xff;
    hash_ *= 1099511628211ull;
  }
  return *this;
}

std::string Fingerprint::hex() const {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(hash_));
  return buf;
}

Fingerprint& Fingerprint::AddFile(const fs::path& path) {
  std::error_code ec;
  Add(path.string());
  const auto size = fs::file_size(path, ec);
  Add(ec ? uint64_t{0} : static_cast<uint64_t>(size));
  const auto mtime = fs::last_write_time(path, ec);
  return Add(ec ? uint64_t{0} : static_cast<uint64_t>(mtime.time_since_epoch().count()));
}

uint64_t SurveyFingerprint(const Survey& survey) {
  Fingerprint f;
  std::error_code ec;
  if (fs::is_regular_file(survey.manifest, ec)) {
    Result<std::string> text = ReadSmallFile(survey.manifest);
    f.Add(text.ok() ? *text : std::string("unreadable"));
  } else {
    f.Add(survey.manifest.string());
  }
  for (const SurveyImage& im : survey.images) {
    f.AddFile(im.file).Add(static_cast<uint64_t>(im.strip)).Add(static_cast<uint64_t>(im.order));
  }
  return f.value();
}

Checkpoints::Checkpoints(fs::path out_dir) : dir_(std::move(out_dir)) {}

void Checkpoints::Load() {
  stages_.clear();
  Result<std::string> text = ReadSmallFile(dir_ / "checkpoints.json");
  if (!text.ok()) return;
  const nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (!j.is_object() || !j.contains("stages") || !j["stages"].is_object()) return;
  for (const auto& [name, e] : j["stages"].items()) {
    if (!e.is_object() || !e.contains("fingerprint") || !e["fingerprint"].is_string()) continue;
    Entry entry;
    entry.fingerprint = std::stoull(e["fingerprint"].get<std::string>(), nullptr, 16);
    if (e.contains("outputs") && e["outputs"].is_array()) {
      for (const auto& o : e["outputs"]) {
        if (o.is_string()) entry.outputs.push_back(o.get<std::string>());
      }
    }
    stages_[name] = entry;
  }
}

bool Checkpoints::Complete(const std::string& stage, uint64_t fingerprint) const {
  const auto it = stages_.find(stage);
  if (it == stages_.end() || it->second.fingerprint != fingerprint) return false;
  std::error_code ec;
  for (const std::string& o : it->second.outputs) {
    if (!fs::exists(dir_ / o, ec)) return false;
  }
  return true;
}

Status Checkpoints::MarkComplete(const std::string& stage, uint64_t fingerprint,
                                 const std::vector<std::string>& outputs) {
  stages_[stage] = Entry{fingerprint, outputs};
  return Save();
}

Status Checkpoints::Invalidate(const std::string& stage) {
  if (stages_.erase(stage) == 0) return Status::Ok();
  return Save();
}

Status Checkpoints::Save() const {
  nlohmann::json stages = nlohmann::json::object();
  for (const auto& [name, e] : stages_) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(e.fingerprint));
    stages[name] = {{"fingerprint", buf}, {"outputs", e.outputs}};
  }
  const nlohmann::json j = {{"format", "soffit-checkpoints"}, {"version", 1}, {"stages", stages}};
  return WriteFileAtomically(dir_ / "checkpoints.json", j.dump(2) + "\n");
}

}  // namespace soffit
