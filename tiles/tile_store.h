// TileStore: where the tile cache puts dirty tiles it evicts, on local scratch disk.
//
// Layout: the store owns one private folder, "<scratch_dir>/soffit-tiles-<pid>-<n>", and one
// file per cache layer in it ("layer-007.tiles"), created on the layer's first write. A tile
// occupies an extent of its file (a multiple of 4 KiB); the index from key to extent lives in
// memory only, because the store is scratch that never outlives the run. A tile rewritten in
// place reuses its extent when it fits, otherwise it moves and the old extent goes on a free
// list that later writes reuse (best fit), so a layer's file grows to the largest set of
// tiles held at once, not to the number of writes. An all-zero tile (untouched canvas, no-data
// borders) takes no disk at all.
//
// Compression: kNone by default (the cache spills whole tiles and disk bandwidth is rarely the
// bottleneck next to warping); kZstd (level 1, a few hundred MB/s per core) saves disk and I/O
// on smooth or sparse canvases. A tile that does not shrink is stored raw.
//
// Disk limit: the bytes of all layer files together never exceed `disk_limit_bytes`; a write
// that would pass it fails with kIoError naming the folder and the limit, and the store is
// left as it was (the caller keeps the tile in memory). The default (0) is 90% of the space
// free on the scratch file system when the store is created; a negative value means no limit
// of ours (a full disk is still reported, with the folder's name).
//
// Lifetime: the destructor closes the files and removes the folder with everything in it
// (RAII), on success and failure alike. A run killed with SIGKILL leaves its folder behind;
// it is named after the pid so it can be told apart and removed.
//
// Thread safety: every method may be called from many threads at once (pread/pwrite on
// shared descriptors; the index is guarded per layer). Calls for one key must not overlap
// (the tile cache guarantees that: a key is read or written by one thread at a time).
// Memory: the index costs ~64 bytes per stored tile; with zstd, each Write or Read in flight
// uses a codec context and a buffer of a tile's size, pooled in the store (io/scratch_pool.h)
// and freed with it.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>

#include "io/scratch_pool.h"
#include "io/status.h"
#include "tiles/tile_key.h"

namespace soffit {

enum class TileCompression { kNone, kZstd };

struct TileStoreOptions {
  // Parent of the store's folder: the run's scratch folder. Empty means the system's
  // temporary directory. Must exist or be creatable.
  std::filesystem::path scratch_dir;
  // See "Disk limit" above: 0 = 90% of free space at creation, < 0 = unlimited.
  int64_t disk_limit_bytes = 0;
  TileCompression compression = TileCompression::kNone;
};

struct TileStoreStats {
  int64_t tiles_written = 0;
  int64_t tiles_read = 0;
  int64_t bytes_written = 0;       // tile bytes handed to Write (before compression)
  int64_t bytes_read = 0;          // tile bytes returned by Read (after decompression)
  int64_t disk_bytes_written = 0;  // bytes that reached the files
  int64_t disk_bytes = 0;          // current size of all layer files
  int64_t tiles_stored = 0;        // current number of tiles with a copy in the store
};

class TileStore {
 public:
  static constexpr int64_t kExtentAlignment = 4096;

  // Creates the store's folder under options.scratch_dir.
  static Result<std::unique_ptr<TileStore>> Create(const TileStoreOptions& options);
  ~TileStore();
  TileStore(const TileStore&) = delete;
  TileStore& operator=(const TileStore&) = delete;

  // Stores a copy of `pixels` under `key`, replacing any earlier copy. On error the caller
  // must keep its pixels: the earlier copy may be gone (a failed in-place rewrite cannot be
  // trusted), and nothing else changed.
  Status Write(TileKey key, std::span<const std::byte> pixels);
  // Copies the stored tile into `out` and returns true, or returns false when the store holds
  // no copy of `key`. `out` must have the size the tile was written with.
  Result<bool> Read(TileKey key, std::span<std::byte> out) const;
  bool Contains(TileKey key) const;
  // Forgets the stored copy of `key`, if any; its file space is reused by later writes.
  // Must not overlap with a Write or Read of the same key.
  void Remove(TileKey key);
  // Forgets every tile of `layer` and deletes its file. No call for that layer may overlap.
  Status RemoveLayer(uint32_t layer);

  const std::filesystem::path& folder() const { return folder_; }
  // The limit in force (resolved from the options); < 0 when unlimited.
  int64_t disk_limit_bytes() const { return disk_limit_; }
  int64_t disk_bytes() const { return disk_bytes_.load(std::memory_order_relaxed); }
  TileStoreStats stats() const;

 private:
  struct Layer;
  struct ZstdScratch;

  TileStore(std::filesystem::path folder, int64_t disk_limit, TileCompression compression);
  Layer& LayerFor(uint32_t layer) const;
  Status OpenLayerFile(Layer& layer, uint32_t id);
  // Claims `bytes` of the disk limit, or fails naming the folder.
  Status ClaimDisk(int64_t bytes, TileKey key);

  std::filesystem::path folder_;
  int64_t disk_limit_;
  TileCompression compression_;
  std::unique_ptr<Layer[]> layers_;  // TileKey::kMaxLayer + 1 of them
  std::atomic<int64_t> disk_bytes_{0};
  mutable std::atomic<int64_t> tiles_written_{0};
  mutable std::atomic<int64_t> tiles_read_{0};
  mutable std::atomic<int64_t> bytes_written_{0};
  mutable std::atomic<int64_t> bytes_read_{0};
  mutable std::atomic<int64_t> disk_bytes_written_{0};
  std::atomic<int64_t> tiles_stored_{0};
  mutable ScratchPool<ZstdScratch> zstd_;
};

}  // namespace soffit
