// TileJournal: a crash-safe record of the canvas tiles a render has finished, so a render that
// is killed (kill -9, a crash, a power cut) resumes at its next tile instead of its first.
//
// The render is deterministic, so a journalled tile is exactly the tile a rerun would render:
// feeding it back instead gives byte-identical outputs. A journal belongs to one render: the
// caller's fingerprint covers everything the tiles depend on (alignment, options, photometric
// model, tile size); a journal with another fingerprint is discarded on Open.
//
// File: a 16-byte header ("SOFFITJ1", the fingerprint), then one record per tile: a 24-byte
// header (magic, CRC-32 of the payload, tile index, raw size, payload size) and the tile's
// pixels compressed with zstd (level 1: the journal must not slow the render). Records are
// appended with one write(2) each and never rewritten. Open reads the record headers, checks
// each payload's CRC, and cuts the file after the last intact record, so a torn final record
// (the process died mid-write, or the OS lost the file's tail) costs that one tile. There is
// no fsync per tile: after a process crash the page cache still holds everything written;
// after an OS crash the CRCs find what was lost.
//
// Disk: about the compressed size of level 0 (for concrete texture, roughly half of its RGBA
// bytes). Remove() deletes the file once the render's outputs are complete.
// Thread safety: Get and Put may be called from many threads at once (pread; appends under a
// mutex). Memory: an index entry per journalled tile; compression buffers per call.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <unordered_map>

#include "io/status.h"

namespace soffit {

class TileJournal {
 public:
  static Result<std::unique_ptr<TileJournal>> Open(const std::filesystem::path& path,
                                                   uint64_t fingerprint);
  ~TileJournal();
  TileJournal(const TileJournal&) = delete;
  TileJournal& operator=(const TileJournal&) = delete;

  // Intact tiles found by Open (0 for a new journal).
  int64_t recovered() const { return recovered_; }
  // True when tile `index` is journalled with exactly `bytes` bytes and is intact; its pixels
  // are then in `out`. False otherwise (the caller renders it).
  bool Get(int64_t index, void* out, size_t bytes) const;
  Status Put(int64_t index, const void* data, size_t bytes);
  // Deletes the journal file (the render is complete). No Get or Put after it.
  Status Remove();

  const std::filesystem::path& path() const { return path_; }

 private:
  struct Entry {
    uint64_t offset = 0;  // of the payload
    uint32_t raw = 0, payload = 0, crc = 0;
  };
  TileJournal(std::filesystem::path path, int fd) : path_(std::move(path)), fd_(fd) {}

  std::filesystem::path path_;
  int fd_ = -1;
  int64_t recovered_ = 0;
  mutable std::mutex mu_;  // guards end_ and index_
  uint64_t end_ = 0;
  std::unordered_map<int64_t, Entry> index_;
};

}  // namespace soffit
