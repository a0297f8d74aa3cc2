#include "tiles/tile_cache.h"

#include <tbb/task_arena.h>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <new>
#include <sstream>
#include <unordered_map>


#include "io/process_memory.h"
#include "io/progress.h"

namespace soffit {
namespace {

enum class EntryState : uint8_t {
  kLoading,   // placeholder: a requester is filling it, others wait on the shard
  kReady,     // resident and usable
  kSpilling,  // chosen as a dirty victim: being written to the store, others wait
  kFailed,    // the fill failed; `failure` is returned to every requester
};

constexpr int kStripeCount = 64;

std::atomic<int> g_next_stripe{0};

}  // namespace

struct TileCache::Entry {
  TileKey key;
  int64_t size = 0;
  std::unique_ptr<std::byte[]> pixels;
  // Incremented only under the shard mutex (so a sweeper holding it sees a stable zero);
  // decremented anywhere, without a lock, when a handle is released.
  std::atomic<int32_t> pins{0};
  // Guarded by the shard mutex.
  EntryState state = EntryState::kLoading;
  bool dirty = false;
  bool referenced = true;
  Status failure;
};

struct alignas(64) TileCache::Shard {
  std::mutex mutex;
  std::condition_variable cv;  // a load or a spill of this shard finished
  std::unordered_map<uint64_t, std::unique_ptr<Entry>> map;
};

struct TileCache::Layer {
  std::atomic<bool> active{false};
  bool retired = false;  // a drop left pinned tiles behind: never reuse the id
  std::string name;
  int64_t tile_bytes = 0;
  TileFillFn fill;
};

struct alignas(64) TileCache::CounterStripe {
  std::atomic<int64_t> hits{0};
  std::atomic<int64_t> misses{0};
  std::atomic<int64_t> load_waits{0};
  std::atomic<int64_t> fills{0};
  std::atomic<int64_t> evictions{0};
  std::atomic<int64_t> dirty_evictions{0};
  std::atomic<int64_t> bytes_spilled{0};
  std::atomic<int64_t> bytes_reread{0};
  std::atomic<int64_t> overshoots{0};
};

// A tile the sweep chose. A clean one is already out of the map (`owned`); a dirty one is
// still in it, in state kSpilling, until its pixels are safely in the store.
struct TileCache::Victim {
  Entry* entry = nullptr;
  std::unique_ptr<Entry> owned;
  bool dirty = false;
};

namespace {
void Bump(std::atomic<int64_t>& counter, int64_t n = 1) {
  counter.fetch_add(n, std::memory_order_relaxed);
}
}  // namespace

TileHandle& TileHandle::operator=(TileHandle&& other) noexcept {
  if (this != &other) {
    Release();
    cache_ = other.cache_;
    entry_ = other.entry_;
    data_ = other.data_;
    size_ = other.size_;
    key_ = other.key_;
    writable_ = other.writable_;
    other.cache_ = nullptr;
    other.entry_ = nullptr;
    other.data_ = nullptr;
    other.size_ = 0;
  }
  return *this;
}

void TileHandle::Release() {
  if (entry_ != nullptr) {
    cache_->Unpin(entry_, size_);
    entry_ = nullptr;
    cache_ = nullptr;
    data_ = nullptr;
    size_ = 0;
  }
}

std::string TileCacheStats::ToString() const {
  std::ostringstream os;
  os << "tile cache: " << hits << " hits, " << misses << " misses (" << fills << " filled), "
     << evictions << " evictions (" << dirty_evictions << " spilled), spilled "
     << FormatBytes(static_cast<double>(bytes_spilled)) << ", re-read "
     << FormatBytes(static_cast<double>(bytes_reread)) << ", peak "
     << FormatBytes(static_cast<double>(peak_bytes)) << " of "
     << FormatBytes(static_cast<double>(budget_bytes)) << " budget";
  if (overshoots > 0) os << " (" << overshoots << " allocations over budget, all else pinned)";
  os << ", store " << FormatBytes(static_cast<double>(store.disk_bytes)) << " on disk";
  return os.str();
}

Result<std::unique_ptr<TileCache>> TileCache::Create(const TileCacheOptions& options) {
  if (options.budget_bytes < 0) {
    return Status::Invalid("tile cache: budget_bytes: must not be negative, got " +
                           std::to_string(options.budget_bytes));
  }
  if (options.shard_count < 1 || options.shard_count > 4096) {
    return Status::Invalid("tile cache: shard_count: must be in [1, 4096], got " +
                           std::to_string(options.shard_count));
  }
  Result<std::unique_ptr<TileStore>> store = TileStore::Create(options.store);
  if (!store.ok()) return store.status();
  return std::unique_ptr<TileCache>(new TileCache(options, std::move(store).value()));
}

TileCache::TileCache(const TileCacheOptions& options, std::unique_ptr<TileStore> store)
    : budget_(options.budget_bytes),
      return_freed_(options.return_freed),
      store_(std::move(store)),
      layers_(new Layer[TileKey::kMaxLayer + 1]),
      stripes_(new CounterStripe[kStripeCount]) {
  size_t shards = 1;
  while (shards < static_cast<size_t>(options.shard_count)) shards <<= 1;
  shard_mask_ = shards - 1;
  shards_.reserve(shards);
  for (size_t i = 0; i < shards; ++i) shards_.push_back(std::make_unique<Shard>());
}

TileCache::~TileCache() = default;

TileCache::Shard& TileCache::ShardFor(uint64_t packed) const {
  return *shards_[TileKeyHash::Mix(packed) & shard_mask_];
}

TileCache::CounterStripe& TileCache::Counters() const {
  thread_local const int stripe = g_next_stripe.fetch_add(1) % kStripeCount;
  return stripes_[stripe];
}

void TileCache::AddHeld(int64_t delta) {
  int64_t now = held_.fetch_add(delta, std::memory_order_relaxed) + delta;
  if (delta > 0) UpdatePeak(now);
}

void TileCache::ReturnFreed(int64_t bytes) {
  // "Freed memory" (tile_cache.h). One thread looks per period; the others go on.
  if (!return_freed_) return;
  const int64_t period = std::max<int64_t>(budget_ / 8, int64_t{4} << 20);
  int64_t freed = freed_since_trim_.fetch_add(bytes, std::memory_order_relaxed) + bytes;
  if (freed < period || !freed_since_trim_.compare_exchange_strong(freed, 0)) return;
#if defined(__GLIBC__)
  std::unique_lock lock(trim_mutex_, std::try_to_lock);
  if (!lock.owns_lock()) return;
  // What the process holds beyond the cache's tiles: freed tiles that stay resident grow it.
  // A heap whose freed blocks are reused (tiles of one size) keeps it flat, and trimming that
  // would only make the next allocations fault their pages in again.
  const int64_t resident = ResidentBytes();
  if (resident <= 0) return;  // unknown
  const int64_t excess = resident - held_.load(std::memory_order_relaxed);
  if (excess > excess_after_trim_ + period / 2) {
    malloc_trim(0);
    excess_after_trim_ = ResidentBytes() - held_.load(std::memory_order_relaxed);
  } else {
    excess_after_trim_ = std::min(excess_after_trim_, excess);
  }
#endif
}

void TileCache::UpdatePeak(int64_t now) {
  int64_t peak = peak_.load(std::memory_order_relaxed);
  while (now > peak && !peak_.compare_exchange_weak(peak, now, std::memory_order_relaxed)) {
  }
}

Result<uint32_t> TileCache::RegisterLayer(TileLayerOptions options) {
  if (options.tile_bytes <= 0) {
    return Status::Invalid("tile cache: layer '" + options.name +
                           "': tile_bytes: must be positive, got " +
                           std::to_string(options.tile_bytes));
  }
  std::lock_guard lock(layers_mutex_);
  for (uint32_t id = 0; id <= TileKey::kMaxLayer; ++id) {
    Layer& layer = layers_[id];
    if (layer.active.load(std::memory_order_relaxed) || layer.retired) continue;
    layer.name = std::move(options.name);
    layer.tile_bytes = options.tile_bytes;
    layer.fill = std::move(options.fill);
    layer.active.store(true, std::memory_order_release);
    return id;
  }
  return Status::Internal("tile cache: all " + std::to_string(TileKey::kMaxLayer + 1) +
                          " layers are in use; cannot register '" + options.name + "'");
}

int64_t TileCache::tile_bytes(uint32_t layer) const {
  if (layer > TileKey::kMaxLayer || !layers_[layer].active.load(std::memory_order_acquire)) {
    return 0;
  }
  return layers_[layer].tile_bytes;
}

Status TileCache::DropLayer(uint32_t id) {
  if (id > TileKey::kMaxLayer || !layers_[id].active.load(std::memory_order_acquire)) {
    return Status::Internal("tile cache: DropLayer of unregistered layer " + std::to_string(id));
  }
  Layer& layer = layers_[id];
  std::string pinned_key;
  for (auto& shard_ptr : shards_) {
    Shard& shard = *shard_ptr;
    std::vector<std::unique_ptr<Entry>> freed;
    {
      std::unique_lock lock(shard.mutex);
      bool again = true;
      while (again) {
        again = false;
        for (auto it = shard.map.begin(); it != shard.map.end();) {
          Entry& e = *it->second;
          if (e.key.layer != id) {
            ++it;
            continue;
          }
          if (e.state == EntryState::kLoading || e.state == EntryState::kSpilling) {
            shard.cv.wait(lock);
            again = true;  // the map may have changed while we waited
            break;
          }
          if (e.pins.load(std::memory_order_acquire) > 0) {
            if (pinned_key.empty()) pinned_key = e.key.ToString();
            ++it;
            continue;
          }
          freed.push_back(std::move(it->second));
          it = shard.map.erase(it);
        }
      }
    }
    int64_t bytes = 0;
    for (auto& e : freed) {
      if (e->pixels) {
        AddHeld(-e->size);
        bytes += e->size;
        tiles_held_.fetch_sub(1, std::memory_order_relaxed);
      }
    }
    freed.clear();
    if (bytes > 0) ReturnFreed(bytes);
  }
  std::lock_guard lock(layers_mutex_);
  if (!pinned_key.empty()) {
    layer.retired = true;
    return Status::Internal("tile cache: layer '" + layer.name + "' dropped while tile " +
                            pinned_key + " is still pinned");
  }
  layer.active.store(false, std::memory_order_release);
  layer.fill = nullptr;
  return store_->RemoveLayer(id);
}

void TileCache::Pin(Entry& e) {
  if (e.pins.fetch_add(1, std::memory_order_relaxed) == 0) {
    pinned_.fetch_add(e.size, std::memory_order_relaxed);
  }
}

void TileCache::Unpin(void* entry, int64_t size) {
  // After the decrement the entry may be evicted and freed at once: touch it no more.
  Entry* e = static_cast<Entry*>(entry);
  if (e->pins.fetch_sub(1, std::memory_order_release) == 1) {
    pinned_.fetch_sub(size, std::memory_order_relaxed);
  }
}

Result<TileHandle> TileCache::Acquire(TileKey key, TileAccess access) {
  if (!key.IsValid() || !layers_[key.layer].active.load(std::memory_order_acquire)) {
    return Status::Internal("tile cache: Acquire of tile " + key.ToString() +
                            (key.IsValid() ? " of an unregistered layer" : ": key out of range"));
  }
  const Layer& layer = layers_[key.layer];
  const int64_t size = layer.tile_bytes;
  const bool writes = access != TileAccess::kRead;
  CounterStripe& counters = Counters();
  const uint64_t packed = key.Pack();
  Shard& shard = ShardFor(packed);

  std::unique_lock lock(shard.mutex);
  while (true) {
    auto it = shard.map.find(packed);
    if (it == shard.map.end()) break;
    Entry& e = *it->second;
    if (e.state == EntryState::kReady) {
      Pin(e);
      e.referenced = true;
      if (writes) e.dirty = true;
      Bump(counters.hits);
      return TileHandle(this, &e, e.pixels.get(), size, key, writes);
    }
    if (e.state == EntryState::kFailed) return e.failure;
    Bump(counters.load_waits);
    shard.cv.wait(lock);
  }

  // Miss: a pinned placeholder makes other requesters of this key wait for our load.
  auto owned = std::make_unique<Entry>();
  Entry& e = *owned;
  e.key = key;
  e.size = size;
  e.dirty = writes;
  Pin(e);
  shard.map.emplace(packed, std::move(owned));
  lock.unlock();
  Bump(counters.misses);

  auto abandon = [&](Status why, bool remember) -> Status {
    // The placeholder's pin is ours; nobody else can have pinned a loading entry.
    std::unique_ptr<Entry> gone;
    {
      std::lock_guard relock(shard.mutex);
      e.pins.store(0, std::memory_order_relaxed);
      pinned_.fetch_sub(size, std::memory_order_relaxed);
      if (e.pixels) {
        e.pixels.reset();
        AddHeld(-size);
        tiles_held_.fetch_sub(1, std::memory_order_relaxed);
      }
      if (remember) {
        e.state = EntryState::kFailed;
        e.failure = why;
      } else {
        auto found = shard.map.find(packed);
        gone = std::move(found->second);
        shard.map.erase(found);
      }
    }
    shard.cv.notify_all();
    return why;
  };

  Status s = Reserve(size, &e.pixels);
  if (!s.ok()) return abandon(std::move(s), /*remember=*/false);
  if (!e.pixels) e.pixels.reset(new (std::nothrow) std::byte[static_cast<size_t>(size)]);
  if (!e.pixels) {
    AddHeld(-size);
    return abandon(Status::Internal("tile cache: out of memory allocating tile " + key.ToString()),
                   /*remember=*/false);
  }
  tiles_held_.fetch_add(1, std::memory_order_relaxed);
  if (access != TileAccess::kOverwrite) {
    s = Fill(layer, key, {e.pixels.get(), static_cast<size_t>(size)});
    if (!s.ok()) return abandon(std::move(s), /*remember=*/true);
  }
  {
    std::lock_guard relock(shard.mutex);
    e.state = EntryState::kReady;
  }
  shard.cv.notify_all();
  {
    std::lock_guard clock(clock_mutex_);
    ring_.push_back(packed);
  }
  return TileHandle(this, &e, e.pixels.get(), size, key, writes);
}

bool TileCache::Discard(TileKey key) {
  const uint64_t packed = key.Pack();
  Shard& shard = ShardFor(packed);
  std::unique_ptr<Entry> gone;
  {
    std::lock_guard lock(shard.mutex);
    auto it = shard.map.find(packed);
    if (it != shard.map.end()) {
      Entry& e = *it->second;
      if (e.state == EntryState::kLoading || e.state == EntryState::kSpilling ||
          e.pins.load(std::memory_order_acquire) > 0) {
        return false;
      }
      gone = std::move(it->second);
      shard.map.erase(it);
    }
    // Under the shard lock, so no load of this key can read the copy while it is forgotten.
    store_->Remove(key);
  }
  // The clock ring keeps the key until the hand meets it and finds no tile (a stale slot).
  if (gone && gone->pixels) {
    const int64_t size = gone->size;
    AddHeld(-size);
    tiles_held_.fetch_sub(1, std::memory_order_relaxed);
    gone.reset();
    ReturnFreed(size);
  }
  return true;
}

Status TileCache::Fill(const Layer& layer, TileKey key, std::span<std::byte> pixels) {
  CounterStripe& counters = Counters();
  Result<bool> stored = store_->Read(key, pixels);
  if (!stored.ok()) return stored.status();
  if (*stored) {
    Bump(counters.bytes_reread, static_cast<int64_t>(pixels.size()));
    return Status::Ok();
  }
  Bump(counters.fills);
  if (!layer.fill) {
    std::memset(pixels.data(), 0, pixels.size());
    return Status::Ok();
  }
  // Isolated: a fill that runs TBB work must not, while it waits, pick up a task that waits
  // for this very load (a self-deadlock no caller could see coming).
  Status filled;
  tbb::this_task_arena::isolate([&] { filled = layer.fill(key, pixels); });
  return filled;
}

Status TileCache::Reserve(int64_t bytes, std::unique_ptr<std::byte[]>* recycled) {
  int64_t cur = held_.load(std::memory_order_relaxed);
  while (true) {
    if (cur + bytes <= budget_) {
      if (held_.compare_exchange_weak(cur, cur + bytes, std::memory_order_relaxed)) {
        UpdatePeak(cur + bytes);
        return Status::Ok();
      }
      continue;
    }
    Victim victim;
    if (PickVictim(&victim)) {
      // A victim of the requested size hands its buffer (and its share of the budget) straight
      // to the new tile: no free/malloc pair, so the heap does not fragment across threads.
      // Only within budget: after an overshoot, evictions must bring bytes held back down.
      std::unique_ptr<std::byte[]> freed;
      const bool reuse =
          victim.entry->size == bytes && held_.load(std::memory_order_relaxed) <= budget_;
      SOFFIT_RETURN_IF_ERROR(Evict(victim, reuse ? &freed : nullptr));
      if (freed) {
        *recycled = std::move(freed);
        return Status::Ok();
      }
      cur = held_.load(std::memory_order_relaxed);
      continue;
    }
    if (evictions_in_flight_.load(std::memory_order_acquire) > 0) {
      // Another thread's victim is about to free its bytes: wait for it rather than go over.
      std::unique_lock lock(room_mutex_);
      room_cv_.wait_for(lock, std::chrono::milliseconds(1),
                        [&] { return evictions_in_flight_.load(std::memory_order_acquire) == 0; });
      cur = held_.load(std::memory_order_relaxed);
      continue;
    }
    // Every resident tile is pinned or loading for a requester who will pin it: going over by
    // this (pinned) tile keeps bytes held <= budget + pinned bytes, and nobody deadlocks.
    Bump(Counters().overshoots);
    AddHeld(bytes);
    return Status::Ok();
  }
}

bool TileCache::PickVictim(Victim* victim) {
  std::lock_guard clock(clock_mutex_);
  // Two full turns: the first may only clear reference bits.
  size_t budget_steps = 2 * ring_.size() + 1;
  while (!ring_.empty() && budget_steps-- > 0) {
    if (hand_ >= ring_.size()) hand_ = 0;
    const uint64_t packed = ring_[hand_];
    auto remove_slot = [&] {
      ring_[hand_] = ring_.back();
      ring_.pop_back();
    };
    Shard& shard = ShardFor(packed);
    std::lock_guard lock(shard.mutex);
    auto it = shard.map.find(packed);
    if (it == shard.map.end() || it->second->state == EntryState::kFailed) {
      remove_slot();  // stale: its layer was dropped or the tile discarded
      continue;
    }
    Entry& e = *it->second;
    if (e.state != EntryState::kReady || e.pins.load(std::memory_order_acquire) > 0) {
      ++hand_;
      continue;
    }
    if (e.referenced) {
      e.referenced = false;
      ++hand_;
      continue;
    }
    remove_slot();
    evictions_in_flight_.fetch_add(1, std::memory_order_acq_rel);
    victim->entry = &e;
    victim->dirty = e.dirty;
    if (e.dirty) {
      e.state = EntryState::kSpilling;
    } else {
      victim->owned = std::move(it->second);
      shard.map.erase(it);
    }
    return true;
  }
  return false;
}

Status TileCache::Evict(Victim& victim, std::unique_ptr<std::byte[]>* keep_buffer) {
  CounterStripe& counters = Counters();
  Entry& e = *victim.entry;
  const int64_t size = e.size;
  Status result;
  if (victim.dirty) {
    // No lock held: the tile is unpinned and kSpilling, so nobody else touches its pixels.
    result = store_->Write(e.key, {e.pixels.get(), static_cast<size_t>(size)});
    const uint64_t packed = e.key.Pack();
    Shard& shard = ShardFor(packed);
    {
      std::lock_guard lock(shard.mutex);
      if (result.ok()) {
        auto it = shard.map.find(packed);
        victim.owned = std::move(it->second);
        shard.map.erase(it);
      } else {
        e.state = EntryState::kReady;  // still dirty; the error goes to our caller
        e.referenced = true;
      }
    }
    shard.cv.notify_all();
    if (result.ok()) {
      Bump(counters.dirty_evictions);
      Bump(counters.bytes_spilled, size);
    } else {
      std::lock_guard clock(clock_mutex_);
      ring_.push_back(packed);
    }
  }
  if (victim.owned) {
    if (keep_buffer != nullptr) {
      *keep_buffer = std::move(victim.owned->pixels);  // its bytes stay counted as held
    } else {
      AddHeld(-size);
    }
    const bool freed = victim.owned->pixels != nullptr;
    victim.owned.reset();
    if (freed) ReturnFreed(size);
    tiles_held_.fetch_sub(1, std::memory_order_relaxed);
    Bump(counters.evictions);
  }
  evictions_in_flight_.fetch_sub(1, std::memory_order_acq_rel);
  {
    std::lock_guard lock(room_mutex_);  // pairs with the waiter's predicate check
  }
  room_cv_.notify_all();
  return result;
}

TileCacheStats TileCache::stats() const {
  TileCacheStats s;
  for (int i = 0; i < kStripeCount; ++i) {
    const CounterStripe& c = stripes_[i];
    s.hits += c.hits.load(std::memory_order_relaxed);
    s.misses += c.misses.load(std::memory_order_relaxed);
    s.load_waits += c.load_waits.load(std::memory_order_relaxed);
    s.fills += c.fills.load(std::memory_order_relaxed);
    s.evictions += c.evictions.load(std::memory_order_relaxed);
    s.dirty_evictions += c.dirty_evictions.load(std::memory_order_relaxed);
    s.bytes_spilled += c.bytes_spilled.load(std::memory_order_relaxed);
    s.bytes_reread += c.bytes_reread.load(std::memory_order_relaxed);
    s.overshoots += c.overshoots.load(std::memory_order_relaxed);
  }
  s.budget_bytes = budget_;
  s.bytes_held = bytes_held();
  s.peak_bytes = peak_bytes();
  s.pinned_bytes = pinned_bytes();
  s.tiles_held = tiles_held_.load(std::memory_order_relaxed);
  s.store = store_->stats();
  return s;
}

}  // namespace soffit
