#include "tools/render/tile_journal.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zstd.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "engine/match/binary_codec.h"
#include "io/fd_io.h"

namespace soffit {
namespace {

constexpr char kFileMagic[8] = {'S', 'O', 'F', 'F', 'I', 'T', 'J', '1'};
constexpr uint32_t kRecordMagic = 0x4a544c53;  // "SLTJ"
constexpr size_t kFileHeader = 16;
constexpr size_t kRecordHeader = 24;

struct RecordHeader {
  uint32_t magic = kRecordMagic;
  uint32_t crc = 0;
  int64_t index = 0;
  uint32_t raw = 0;
  uint32_t payload = 0;
};
static_assert(sizeof(RecordHeader) == kRecordHeader);

std::string Errno() { return std::strerror(errno); }

}  // namespace

Result<std::unique_ptr<TileJournal>> TileJournal::Open(const std::filesystem::path& path,
                                                       uint64_t fingerprint) {
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return Status::IoError(path.string() + ": cannot open tile journal: " + Errno());
  std::unique_ptr<TileJournal> j(new TileJournal(path, fd));
  struct stat st {};
  if (::fstat(fd, &st) != 0) return Status::IoError(path.string() + ": " + Errno());
  const uint64_t size = static_cast<uint64_t>(st.st_size);

  char header[kFileHeader];
  bool reuse = size >= kFileHeader && PreadAll(fd, header, kFileHeader, 0).ok() &&
               std::memcmp(header, kFileMagic, 8) == 0;
  if (reuse) {
    uint64_t stored = 0;
    std::memcpy(&stored, header + 8, 8);
    reuse = stored == fingerprint;
  }
  if (reuse) {
    // Index every intact record; stop at the first that is not.
    uint64_t pos = kFileHeader;
    std::vector<char> payload;
    while (pos + kRecordHeader <= size) {
      RecordHeader h;
      if (!PreadAll(fd, &h, kRecordHeader, pos).ok() || h.magic != kRecordMagic || h.index < 0 ||
          pos + kRecordHeader + h.payload > size) {
        break;
      }
      payload.resize(h.payload);
      if (!PreadAll(fd, payload.data(), h.payload, pos + kRecordHeader).ok() ||
          Crc32(std::string_view(payload.data(), payload.size())) != h.crc) {
        break;
      }
      j->index_[h.index] = Entry{pos + kRecordHeader, h.raw, h.payload, h.crc};
      pos += kRecordHeader + h.payload;
    }
    j->end_ = pos;
    j->recovered_ = static_cast<int64_t>(j->index_.size());
    if (pos < size && ::ftruncate(fd, static_cast<off_t>(pos)) != 0) {
      return Status::IoError(path.string() + ": cannot cut the torn tail of the journal: " +
                             Errno());
    }
    return j;
  }
  // New, or another render's: start over.
  if (::ftruncate(fd, 0) != 0) return Status::IoError(path.string() + ": " + Errno());
  std::memcpy(header, kFileMagic, 8);
  std::memcpy(header + 8, &fingerprint, 8);
  if (Status s = PwriteAll(fd, header, kFileHeader, 0); !s.ok()) {
    return Status::IoError(path.string() + ": cannot write the journal header: " + s.message());
  }
  j->end_ = kFileHeader;
  return j;
}

TileJournal::~TileJournal() {
  if (fd_ >= 0) ::close(fd_);
}

bool TileJournal::Get(int64_t index, void* out, size_t bytes) const {
  Entry e;
  {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = index_.find(index);
    if (it == index_.end()) return false;
    e = it->second;
  }
  if (e.raw != bytes) return false;
  std::vector<char> payload(e.payload);
  if (!PreadAll(fd_, payload.data(), e.payload, e.offset).ok()) return false;
  if (Crc32(std::string_view(payload.data(), payload.size())) != e.crc) return false;
  const size_t n = ZSTD_decompress(out, bytes, payload.data(), payload.size());
  return !ZSTD_isError(n) && n == bytes;
}

Status TileJournal::Put(int64_t index, const void* data, size_t bytes) {
  std::vector<char> record(kRecordHeader + ZSTD_compressBound(bytes));
  const size_t n =
      ZSTD_compress(record.data() + kRecordHeader, record.size() - kRecordHeader, data, bytes, 1);
  if (ZSTD_isError(n)) {
    return Status::Internal(path_.string() + ": zstd: " + ZSTD_getErrorName(n));
  }
  RecordHeader h;
  h.index = index;
  h.raw = static_cast<uint32_t>(bytes);
  h.payload = static_cast<uint32_t>(n);
  h.crc = Crc32(std::string_view(record.data() + kRecordHeader, n));
  std::memcpy(record.data(), &h, kRecordHeader);
  std::lock_guard<std::mutex> lock(mu_);
  if (Status s = PwriteAll(fd_, record.data(), kRecordHeader + n, end_); !s.ok()) {
    return Status::IoError(path_.string() + ": cannot append to the tile journal: " + s.message());
  }
  index_[index] = Entry{end_ + kRecordHeader, h.raw, h.payload, h.crc};
  end_ += kRecordHeader + n;
  return Status::Ok();
}

Status TileJournal::Remove() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  std::error_code ec;
  std::filesystem::remove(path_, ec);
  if (ec) return Status::IoError(path_.string() + ": cannot remove the tile journal: " + ec.message());
  return Status::Ok();
}

}  // namespace soffit
