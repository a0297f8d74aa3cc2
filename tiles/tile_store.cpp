#include "tiles/tile_store.h"

#include <fcntl.h>
#include <unistd.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <map>
#include <mutex>
#include <optional>
#include <system_error>
#include <unordered_map>
#include <vector>

#include "io/fd_io.h"
#include "io/progress.h"

namespace soffit {
namespace {

enum class Codec : uint8_t { kRaw, kZstd, kZero };

struct Extent {
  int64_t offset = 0;
  int64_t capacity = 0;  // bytes reserved in the file (multiple of kExtentAlignment)
  int64_t size = 0;      // bytes used (compressed size)
  int64_t raw_size = 0;  // tile bytes
  Codec codec = Codec::kRaw;
};

int64_t RoundUp(int64_t n, int64_t to) { return (n + to - 1) / to * to; }

bool AllZero(std::span<const std::byte> p) {
  // Word-at-a-time: tiles are large and this runs on every spill.
  const std::byte* d = p.data();
  size_t n = p.size();
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    uint64_t w;
    std::memcpy(&w, d + i, 8);
    if (w != 0) return false;
  }
  for (; i < n; ++i) {
    if (d[i] != std::byte{0}) return false;
  }
  return true;
}

std::string ErrnoText(int err) { return std::system_category().message(err); }

std::atomic<int> g_store_counter{0};

}  // namespace

// A zstd context pair and a buffer, one per Write or Read in flight (TileStore::zstd_).
struct TileStore::ZstdScratch {
  ZSTD_CCtx* cctx = nullptr;
  ZSTD_DCtx* dctx = nullptr;
  std::vector<std::byte> buffer;
  ZstdScratch() = default;
  ZstdScratch(const ZstdScratch&) = delete;
  ZstdScratch& operator=(const ZstdScratch&) = delete;
  ~ZstdScratch() {
    ZSTD_freeCCtx(cctx);
    ZSTD_freeDCtx(dctx);
  }
};

struct TileStore::Layer {
  std::mutex mutex;
  int fd = -1;
  int64_t file_end = 0;
  std::unordered_map<uint64_t, Extent> index;
  std::multimap<int64_t, int64_t> free_extents;  // capacity -> offset
};

Result<std::unique_ptr<TileStore>> TileStore::Create(const TileStoreOptions& options) {
  std::error_code ec;
  std::filesystem::path parent = options.scratch_dir;
  if (parent.empty()) {
    parent = std::filesystem::temp_directory_path(ec);
    if (ec) return Status::IoError("tile store: no temporary directory: " + ec.message());
  }
  std::filesystem::path folder = parent / ("soffit-tiles-" + std::to_string(::getpid()) + "-" +
                                           std::to_string(g_store_counter.fetch_add(1)));
  std::filesystem::create_directories(folder, ec);
  if (ec) {
    return Status::IoError(folder.string() +
                           ": cannot create the tile store folder: " + ec.message());
  }
  int64_t limit = options.disk_limit_bytes;
  if (limit == 0) {
    std::filesystem::space_info space = std::filesystem::space(folder, ec);
    if (ec) {
      std::filesystem::remove_all(folder, ec);
      return Status::IoError(folder.string() + ": cannot query free space: " + ec.message());
    }
    limit = static_cast<int64_t>(static_cast<double>(space.available) * 0.9);
  }
  return std::unique_ptr<TileStore>(new TileStore(folder, limit, options.compression));
}

TileStore::TileStore(std::filesystem::path folder, int64_t disk_limit, TileCompression compression)
    : folder_(std::move(folder)),
      disk_limit_(disk_limit),
      compression_(compression),
      layers_(new Layer[TileKey::kMaxLayer + 1]) {}

TileStore::~TileStore() {
  for (uint32_t i = 0; i <= TileKey::kMaxLayer; ++i) {
    if (layers_[i].fd >= 0) ::close(layers_[i].fd);
  }
  std::error_code ec;
  std::filesystem::remove_all(folder_, ec);  // best effort: a destructor cannot report
}

TileStore::Layer& TileStore::LayerFor(uint32_t layer) const { return layers_[layer]; }

Status TileStore::OpenLayerFile(Layer& layer, uint32_t id) {
  char name[32];
  std::snprintf(name, sizeof(name), "layer-%03u.tiles", id);
  std::filesystem::path path = folder_ / name;
  layer.fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (layer.fd < 0) {
    return Status::IoError(path.string() + ": cannot create tile store file: " + ErrnoText(errno));
  }
  return Status::Ok();
}

Status TileStore::ClaimDisk(int64_t bytes, TileKey key) {
  int64_t cur = disk_bytes_.load(std::memory_order_relaxed);
  while (true) {
    if (disk_limit_ >= 0 && cur + bytes > disk_limit_) {
      return Status::IoError(folder_.string() + ": scratch disk limit of " +
                             FormatBytes(static_cast<double>(disk_limit_)) +
                             " reached (tile store holds " + FormatBytes(static_cast<double>(cur)) +
                             "; spilling tile " + key.ToString() +
                             "); raise the limit or give the cache more memory");
    }
    if (disk_bytes_.compare_exchange_weak(cur, cur + bytes, std::memory_order_relaxed)) {
      return Status::Ok();
    }
  }
}

Status TileStore::Write(TileKey key, std::span<const std::byte> pixels) {
  const int64_t raw_size = static_cast<int64_t>(pixels.size());
  Codec codec = Codec::kRaw;
  const std::byte* data = pixels.data();
  int64_t size = raw_size;
  // Held to the end: `data` may point into its buffer.
  std::optional<ScratchPool<ZstdScratch>::Lease> lease;
  if (AllZero(pixels)) {
    codec = Codec::kZero;
    size = 0;
  } else if (compression_ == TileCompression::kZstd) {
    lease.emplace(zstd_.Take());
    ZstdScratch& z = **lease;
    if (z.cctx == nullptr) z.cctx = ZSTD_createCCtx();
    z.buffer.resize(ZSTD_compressBound(pixels.size()));
    size_t n = ZSTD_compressCCtx(z.cctx, z.buffer.data(), z.buffer.size(), pixels.data(),
                                 pixels.size(), 1);
    if (!ZSTD_isError(n) && static_cast<int64_t>(n) < raw_size) {
      codec = Codec::kZstd;
      data = z.buffer.data();
      size = static_cast<int64_t>(n);
    }
  }
  const int64_t capacity = RoundUp(size, kExtentAlignment);

  Layer& layer = LayerFor(key.layer);
  const uint64_t packed = key.Pack();
  Extent target;
  bool in_place = false;
  Extent old;
  bool had_old = false;
  {
    std::lock_guard lock(layer.mutex);
    auto it = layer.index.find(packed);
    if (it != layer.index.end()) {
      old = it->second;
      had_old = true;
    }
    if (had_old && old.capacity >= capacity) {
      target = old;
      in_place = true;
    } else if (capacity > 0) {
      auto fit = layer.free_extents.lower_bound(capacity);
      if (fit != layer.free_extents.end()) {
        target.offset = fit->second;
        target.capacity = fit->first;
        layer.free_extents.erase(fit);
      } else {
        if (layer.fd < 0) SOFFIT_RETURN_IF_ERROR(OpenLayerFile(layer, key.layer));
        SOFFIT_RETURN_IF_ERROR(ClaimDisk(capacity, key));
        target.offset = layer.file_end;
        target.capacity = capacity;
        layer.file_end += capacity;
      }
    }
    target.size = size;
    target.raw_size = raw_size;
    target.codec = codec;
  }

  if (size > 0) {
    Status s = PwriteAll(layer.fd, data, static_cast<size_t>(size),
                         static_cast<uint64_t>(target.offset));
    if (!s.ok()) {
      std::lock_guard lock(layer.mutex);
      if (in_place) {
        layer.index.erase(packed);
        tiles_stored_.fetch_sub(1, std::memory_order_relaxed);
      }
      layer.free_extents.emplace(target.capacity, target.offset);
      return Status::IoError(folder_.string() + ": cannot write tile " + key.ToString() +
                             " to the tile store: " + s.message());
    }
  }
  {
    std::lock_guard lock(layer.mutex);
    layer.index[packed] = target;
    if (!had_old) {
      tiles_stored_.fetch_add(1, std::memory_order_relaxed);
    } else if (!in_place && old.capacity > 0) {
      layer.free_extents.emplace(old.capacity, old.offset);
    }
  }
  tiles_written_.fetch_add(1, std::memory_order_relaxed);
  bytes_written_.fetch_add(raw_size, std::memory_order_relaxed);
  disk_bytes_written_.fetch_add(size, std::memory_order_relaxed);
  return Status::Ok();
}

void TileStore::Remove(TileKey key) {
  Layer& layer = LayerFor(key.layer);
  std::lock_guard lock(layer.mutex);
  auto it = layer.index.find(key.Pack());
  if (it == layer.index.end()) return;
  if (it->second.capacity > 0) layer.free_extents.emplace(it->second.capacity, it->second.offset);
  layer.index.erase(it);
  tiles_stored_.fetch_sub(1, std::memory_order_relaxed);
}

Result<bool> TileStore::Read(TileKey key, std::span<std::byte> out) const {
  Layer& layer = LayerFor(key.layer);
  Extent e;
  int fd;
  {
    std::lock_guard lock(layer.mutex);
    auto it = layer.index.find(key.Pack());
    if (it == layer.index.end()) return false;
    e = it->second;
    fd = layer.fd;
  }
  if (e.raw_size != static_cast<int64_t>(out.size())) {
    return Status::Internal("tile store: tile " + key.ToString() + " was stored with " +
                            std::to_string(e.raw_size) + " bytes, read asks for " +
                            std::to_string(out.size()));
  }
  auto fail = [&](const std::string& why) {
    return Status::IoError(folder_.string() + ": cannot read tile " + key.ToString() +
                           " from the tile store: " + why);
  };
  switch (e.codec) {
    case Codec::kZero:
      std::memset(out.data(), 0, out.size());
      break;
    case Codec::kRaw: {
      Status s = PreadAll(fd, out.data(), static_cast<size_t>(e.size),
                          static_cast<uint64_t>(e.offset));
      if (!s.ok()) return fail(s.message());
      break;
    }
    case Codec::kZstd: {
      const ScratchPool<ZstdScratch>::Lease lease = zstd_.Take();
      ZstdScratch& z = *lease;
      if (z.dctx == nullptr) z.dctx = ZSTD_createDCtx();
      z.buffer.resize(static_cast<size_t>(e.size));
      Status s = PreadAll(fd, z.buffer.data(), static_cast<size_t>(e.size),
                          static_cast<uint64_t>(e.offset));
      if (!s.ok()) return fail(s.message());
      size_t n =
          ZSTD_decompressDCtx(z.dctx, out.data(), out.size(), z.buffer.data(), z.buffer.size());
      if (ZSTD_isError(n) || n != out.size()) {
        return fail(ZSTD_isError(n) ? ZSTD_getErrorName(n) : "short zstd frame");
      }
      break;
    }
  }
  tiles_read_.fetch_add(1, std::memory_order_relaxed);
  bytes_read_.fetch_add(e.raw_size, std::memory_order_relaxed);
  return true;
}

bool TileStore::Contains(TileKey key) const {
  Layer& layer = LayerFor(key.layer);
  std::lock_guard lock(layer.mutex);
  return layer.index.count(key.Pack()) != 0;
}

Status TileStore::RemoveLayer(uint32_t id) {
  if (id > TileKey::kMaxLayer)
    return Status::Internal("tile store: no layer " + std::to_string(id));
  Layer& layer = LayerFor(id);
  std::lock_guard lock(layer.mutex);
  tiles_stored_.fetch_sub(static_cast<int64_t>(layer.index.size()), std::memory_order_relaxed);
  layer.index.clear();
  layer.free_extents.clear();
  disk_bytes_.fetch_sub(layer.file_end, std::memory_order_relaxed);
  layer.file_end = 0;
  if (layer.fd >= 0) {
    ::close(layer.fd);
    layer.fd = -1;
    char name[32];
    std::snprintf(name, sizeof(name), "layer-%03u.tiles", id);
    std::error_code ec;
    std::filesystem::remove(folder_ / name, ec);
    if (ec) {
      return Status::IoError((folder_ / name).string() + ": cannot remove: " + ec.message());
    }
  }
  return Status::Ok();
}

TileStoreStats TileStore::stats() const {
  TileStoreStats s;
  s.tiles_written = tiles_written_.load(std::memory_order_relaxed);
  s.tiles_read = tiles_read_.load(std::memory_order_relaxed);
  s.bytes_written = bytes_written_.load(std::memory_order_relaxed);
  s.bytes_read = bytes_read_.load(std::memory_order_relaxed);
  s.disk_bytes_written = disk_bytes_written_.load(std::memory_order_relaxed);
  s.disk_bytes = disk_bytes_.load(std::memory_order_relaxed);
  s.tiles_stored = tiles_stored_.load(std::memory_order_relaxed);
  return s;
}

}  // namespace soffit
