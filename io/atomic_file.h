// Output files that appear whole or not at all.
//
// An AtomicFile hands out a temporary path next to the final one ("NAME.tmp-PID-N"); the
// producer writes there and calls Commit(), which fsyncs and renames over the final name. A
// destroyed, uncommitted AtomicFile removes its temporary, so a failed or killed run never
// leaves a half-written file under the final name (a kill -9 can leave a ".tmp-" file,
// which the next run's writer of the same name removes).
// Thread safety: one AtomicFile per thread; distinct files may be written concurrently.
#pragma once

#include <filesystem>
#include <string_view>

#include "io/status.h"

namespace soffit {

class AtomicFile {
 public:
  explicit AtomicFile(std::filesystem::path final_path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  const std::filesystem::path& temp_path() const { return temp_path_; }
  const std::filesystem::path& final_path() const { return final_path_; }
  // Flushes the temporary to disk and renames it to the final path.
  Status Commit();

 private:
  std::filesystem::path final_path_;
  std::filesystem::path temp_path_;
  bool committed_ = false;
};

// Writes `content` to `path` through an AtomicFile.
Status WriteFileAtomically(const std::filesystem::path& path, std::string_view content);
// Reads a whole (small) file, e.g. a manifest.
Result<std::string> ReadSmallFile(const std::filesystem::path& path);

}  // namespace soffit
