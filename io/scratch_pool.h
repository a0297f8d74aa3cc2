// ScratchPool<T>: reusable scratch objects (buffers, codec contexts) for work that runs on many
// threads at once, owned by the object that does the work rather than by the threads.
//
// Why not thread_local: a thread-local lives as long as its thread, and TBB's worker threads
// outlive the job that used them. In `soffit mosaic`, which runs every stage in one process, the
// render's blend arenas and the tile store's zstd buffers stayed resident on the workers under
// the crack stage, whose plan counts only its own memory (docs/mosaic.md, "Memory"). A pool dies
// with its owner, so a stage's scratch goes when the stage does.
//
// Thread safety: Take() and a Lease's release may be called from any threads at once (a mutex
// guards the free list; a lease is used by one thread at a time). Memory: the pool holds at most
// as many objects as were ever leased at once (the job's concurrency), each as large as its
// largest use; Clear() or the destructor frees them. Leases must end before the pool does.
#pragma once

#include <memory>
#include <mutex>
#include <utility>
#include <vector>

namespace soffit {

template <typename T>
class ScratchPool {
 public:
  // One object, the pool's for the lease's lifetime and back to the pool after it.
  class Lease {
   public:
    Lease(ScratchPool* pool, std::unique_ptr<T> object)
        : pool_(pool), object_(std::move(object)) {}
    Lease(Lease&& other) noexcept = default;
    Lease& operator=(Lease&&) = delete;
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    ~Lease() {
      if (object_) pool_->Give(std::move(object_));
    }
    T& operator*() const { return *object_; }
    T* operator->() const { return object_.get(); }
    T* get() const { return object_.get(); }

   private:
    ScratchPool* pool_;
    std::unique_ptr<T> object_;
  };

  ScratchPool() = default;
  ScratchPool(const ScratchPool&) = delete;
  ScratchPool& operator=(const ScratchPool&) = delete;

  // A free object (the one given back last, whose memory is most likely still warm), or a new
  // default-constructed one when every object is leased.
  Lease Take() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!free_.empty()) {
        std::unique_ptr<T> object = std::move(free_.back());
        free_.pop_back();
        return Lease(this, std::move(object));
      }
    }
    return Lease(this, std::make_unique<T>());
  }

  // Objects held free now (leased ones are not counted).
  size_t free_count() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return free_.size();
  }
  // Frees every object not leased.
  void Clear() {
    std::vector<std::unique_ptr<T>> gone;
    std::lock_guard<std::mutex> lock(mutex_);
    gone.swap(free_);
  }

 private:
  void Give(std::unique_ptr<T> object) {
    std::lock_guard<std::mutex> lock(mutex_);
    free_.push_back(std::move(object));
  }

  mutable std::mutex mutex_;
  std::vector<std::unique_ptr<T>> free_;
};

}  // namespace soffit
