// TileCache: the bounded, thread-safe cache that is the only place pixels live between stages.
//
// Model. The cache holds fixed-size tiles named by TileKey. A caller registers a *layer*
// (one per canvas) with its tile byte size and a fill function that creates a tile the cache
// has never seen (e.g. renders it, or zero-fills a new canvas), then Acquire()s tiles as
// TileHandles. A handle *pins* its tile: pinned pixels are never evicted or freed, so a worker
// can read or write them without further locking.
//
// Memory bound. Bytes held (the pixel buffers of all resident tiles) never exceed
// `budget_bytes` by more than the bytes of tiles pinned at that moment: before allocating a
// tile the cache evicts unpinned tiles until the new one fits, and only when every resident
// tile is pinned (or being loaded for a requester who will pin it) does it go over budget by
// that one tile rather than fail or deadlock. So with W workers each holding at most P
// handles, bytes held <= budget + W * P * tile_bytes. The cache's own bookkeeping (~150 bytes
// per resident tile, the store's index, one zstd buffer per spilling thread) is outside the
// budget and small next to it. Size the budget from the run's `--memory` minus the other
// consumers (OpenImageIO's ImageCache, per-thread scratch); see docs/tile-cache.md.
//
// Freed memory. Tiles of a layer set come in several sizes (a stage's canvases, its pyramids'
// levels) and are freed in an order no allocator predicts, so glibc's heap fragments: freed
// buffers it cannot reuse for the next size stay resident (measured on the crack stage: 186 MB
// of live heap under 440 MB of RSS). Every budget/8 of freed tile bytes the cache therefore
// looks at the process's RSS less the bytes it holds and, when that has grown by more than
// budget/16 since the last trim, asks glibc to return the free pages of its heaps
// (malloc_trim), keeping RSS near what is held. Where freed tiles are reused (one tile size: a pyramid) RSS stays flat and nothing is
// trimmed, so their pages are not faulted in again. Elsewhere (no glibc) this does nothing,
// and a caller that keeps its whole heap for reuse turns it off (return_freed = false).
//
// Eviction. A clock (second-chance) sweep over resident tiles, run under one clock lock by
// the thread that needs room: a tile used since the hand last passed gets a second chance,
// pinned and loading tiles are skipped. A *clean* victim (unchanged since it was filled or
// read back) is dropped: the next miss reads its copy from the store or, if it never had one,
// calls the fill function again (which must therefore be a pure function of the key). A
// *dirty* victim (acquired for writing since) is written to the TileStore first, outside the
// clock lock, so several threads spill at once; a requester of a tile being spilled waits for
// the spill and then reads it back. Writing a dirty tile can fail (scratch disk limit, disk
// full): the tile then stays resident and dirty and the Acquire that needed room returns the
// store's error, which names the scratch folder.
//
// Loads. A miss inserts a placeholder, then reads the store or runs the fill function outside
// every lock; other requesters of the same key wait for that one load (no duplicate fills).
// A failed fill is remembered: every later Acquire of that key returns the same Status, until
// the layer is dropped (a broken source is reported once per tile, not retried per pixel).
// Fill functions may Acquire tiles of *other* keys (e.g. a stage reading its input layer) but
// must not form a cycle of keys, and must not Acquire their own key. They run inside
// tbb::this_task_arena::isolate, so TBB work inside a fill cannot steal a task that waits
// for the tile being filled.
//
// Structure. Keys hash onto `shard_count` shards, each a mutex, a condition variable (load
// and spill waits) and a hash map. Statistics are counted in per-thread stripes of relaxed
// atomics and summed by stats(). There is no per-thread micro-cache of the last tiles: a
// handle already amortises the map lock over a whole tile (TiledCanvas pins each tile once per
// region it copies), and a micro-cache entry would have to hold a pin, which the budget could
// not see.
//
// Thread safety: every method may be called from any number of threads at once, except that
// RegisterLayer/DropLayer of a layer must not overlap with use of that layer. The bytes of one
// tile are not locked by the cache: two handles of one tile may read at once; writers must
// write disjoint bytes or synchronise among themselves. Handles must be released before the
// cache is destroyed and before their layer is dropped.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "io/status.h"
#include "tiles/tile_key.h"
#include "tiles/tile_store.h"

namespace soffit {

class TileCache;

enum class TileAccess {
  kRead,       // contents as last written (or filled); the tile stays clean
  kWrite,      // contents as kRead, and the tile becomes dirty
  kOverwrite,  // contents unspecified (no fill, no read-back): the caller writes every byte
};

// Fills a tile that the cache and the store have never held. Called outside every cache lock,
// possibly from several threads at once for different keys; must be deterministic per key.
using TileFillFn = std::function<Status(TileKey key, std::span<std::byte> pixels)>;

struct TileLayerOptions {
  std::string name;        // for logs and errors, e.g. "pyramid level 3"
  int64_t tile_bytes = 0;  // every tile of the layer has this size
  TileFillFn fill;         // empty: new tiles are zero-filled
};

struct TileCacheOptions {
  int64_t budget_bytes = int64_t{1} << 30;  // pixel bytes held; see "Memory bound"
  TileStoreOptions store;                   // scratch folder, disk limit, compression
  int shard_count = 64;                     // rounded up to a power of two
  // "Freed memory": trim the heap as tiles are freed. Off where the caller's heap is meant to
  // stay whole (soffit blend: one tile size, and each trim gave back parts of huge pages that
  // the next tiles then faulted in again 4 KiB at a time).
  bool return_freed = true;
};

struct TileCacheStats {
  int64_t hits = 0;             // Acquires served from memory (including after waiting)
  int64_t misses = 0;           // Acquires that loaded the tile
  int64_t load_waits = 0;       // times a requester waited for another thread's load or spill
  int64_t fills = 0;            // fill-function calls (tiles created, not read back)
  int64_t evictions = 0;        // tiles evicted, clean and dirty
  int64_t dirty_evictions = 0;  // of which written to the store
  int64_t bytes_spilled = 0;    // tile bytes written to the store
  int64_t bytes_reread = 0;     // tile bytes read back from the store
  int64_t overshoots = 0;       // allocations past the budget because all else was pinned
  int64_t budget_bytes = 0;
  int64_t bytes_held = 0;
  int64_t peak_bytes = 0;  // highest bytes_held since creation or ResetPeak()
  int64_t pinned_bytes = 0;
  int64_t tiles_held = 0;
  TileStoreStats store;

  // One line for logs and the run summary.
  std::string ToString() const;
};

// A pinned tile. Move-only; releasing (or destroying) it unpins the tile. A handle from
// Acquire(kRead) must not be written through. The bytes stay valid while the handle lives.
class TileHandle {
 public:
  TileHandle() = default;
  ~TileHandle() { Release(); }
  TileHandle(TileHandle&& other) noexcept { *this = std::move(other); }
  TileHandle& operator=(TileHandle&& other) noexcept;
  TileHandle(const TileHandle&) = delete;
  TileHandle& operator=(const TileHandle&) = delete;

  bool valid() const { return entry_ != nullptr; }
  TileKey key() const { return key_; }
  bool writable() const { return writable_; }
  std::span<const std::byte> bytes() const { return {data_, static_cast<size_t>(size_)}; }
  // Only for handles acquired with kWrite or kOverwrite.
  std::span<std::byte> mutable_bytes() const { return {data_, static_cast<size_t>(size_)}; }
  const std::byte* data() const { return data_; }
  std::byte* mutable_data() const { return data_; }
  int64_t size() const { return size_; }

  void Release();

 private:
  friend class TileCache;
  TileHandle(TileCache* cache, void* entry, std::byte* data, int64_t size, TileKey key,
             bool writable)
      : cache_(cache), entry_(entry), data_(data), size_(size), key_(key), writable_(writable) {}

  TileCache* cache_ = nullptr;
  void* entry_ = nullptr;  // TileCache::Entry, opaque here
  std::byte* data_ = nullptr;
  int64_t size_ = 0;
  TileKey key_;
  bool writable_ = false;
};

class TileCache {
 public:
  // Creates the cache and its TileStore (the store's folder appears under the scratch dir).
  static Result<std::unique_ptr<TileCache>> Create(const TileCacheOptions& options);
  ~TileCache();
  TileCache(const TileCache&) = delete;
  TileCache& operator=(const TileCache&) = delete;

  // Returns the new layer's id (0..TileKey::kMaxLayer). Ids of dropped layers are reused.
  Result<uint32_t> RegisterLayer(TileLayerOptions options);
  // Frees every resident tile of the layer and deletes its store file. Waits for loads and
  // spills of the layer in flight; fails (kInternal) if a tile of the layer is still pinned,
  // in which case the layer stays registered and its pinned tiles resident.
  Status DropLayer(uint32_t layer);
  int64_t tile_bytes(uint32_t layer) const;

  // Pins the tile, loading it first on a miss (see "Loads"). Fails with the fill function's
  // or the store's Status, or kInternal for a key of an unregistered layer.
  Result<TileHandle> Acquire(TileKey key, TileAccess access);

  // Ends the life of a tile nobody will read again: its pixels are freed without being written
  // to the store, and a stored copy is forgotten, so a later Acquire starts it afresh (fill
  // function or zeros). This is how a stage hands back memory and scratch disk as soon as it
  // is done with a tile instead of letting eviction spill it. Returns false, changing nothing,
  // when the tile is busy (pinned, loading or being spilled); true when it is gone (or was
  // never there). Thread safe.
  bool Discard(TileKey key);

  int64_t budget_bytes() const { return budget_; }
  int64_t bytes_held() const { return held_.load(std::memory_order_relaxed); }
  int64_t pinned_bytes() const { return pinned_.load(std::memory_order_relaxed); }
  int64_t peak_bytes() const { return peak_.load(std::memory_order_relaxed); }
  // Starts a new peak measurement (e.g. per stage) from the bytes held now.
  void ResetPeak() { peak_.store(bytes_held(), std::memory_order_relaxed); }
  TileCacheStats stats() const;
  const TileStore& store() const { return *store_; }

 private:
  friend class TileHandle;
  struct Entry;
  struct Shard;
  struct Layer;
  struct CounterStripe;
  struct Victim;

  TileCache(const TileCacheOptions& options, std::unique_ptr<TileStore> store);
  Shard& ShardFor(uint64_t packed) const;
  CounterStripe& Counters() const;
  void Pin(Entry& e);
  void Unpin(void* entry, int64_t size);
  // Makes room for `bytes` more and counts them as held (see "Memory bound"). May hand back
  // an evicted tile's buffer of that size in `recycled` (already counted) instead.
  Status Reserve(int64_t bytes, std::unique_ptr<std::byte[]>* recycled);
  bool PickVictim(Victim* victim);
  // Spills (if dirty) and frees the victim; with `keep_buffer`, moves its pixels there instead
  // of freeing them, and leaves their bytes counted as held.
  Status Evict(Victim& victim, std::unique_ptr<std::byte[]>* keep_buffer = nullptr);
  Status Fill(const Layer& layer, TileKey key, std::span<std::byte> pixels);
  void AddHeld(int64_t delta);
  void UpdatePeak(int64_t now);

  const int64_t budget_;
  const bool return_freed_;
  std::unique_ptr<TileStore> store_;
  std::vector<std::unique_ptr<Shard>> shards_;
  uint64_t shard_mask_;
  std::unique_ptr<Layer[]> layers_;  // TileKey::kMaxLayer + 1 slots
  std::mutex layers_mutex_;          // registration only
  std::unique_ptr<CounterStripe[]> stripes_;

  // Clock ring: packed keys of resident, ready tiles, swept by `hand_`. A key whose tile is
  // gone (dropped layer) is removed when the hand meets it.
  std::mutex clock_mutex_;
  std::vector<uint64_t> ring_;
  size_t hand_ = 0;

  std::atomic<int64_t> held_{0};
  std::atomic<int64_t> peak_{0};
  std::atomic<int64_t> pinned_{0};
  std::atomic<int64_t> tiles_held_{0};
  std::atomic<int> evictions_in_flight_{0};
  // "Freed memory": tile bytes freed since the last look, and RSS less the bytes held after
  // the last trim.
  std::atomic<int64_t> freed_since_trim_{0};
  std::mutex trim_mutex_;
  int64_t excess_after_trim_ = 0;
  void ReturnFreed(int64_t bytes);  // after `bytes` of tile buffers were freed
  std::mutex room_mutex_;  // with room_cv_: wait for a spill in flight to free its bytes
  std::condition_variable room_cv_;
};

}  // namespace soffit
