// Runs a pyramid writer's tile work in the background, so that encoding overlaps the pyramid
// computation that feeds the writer.
//
// A writer's TileReady() turns newly complete output tiles into jobs and Submit()s them, then
// returns to the builder at once. A background thread takes whatever jobs are queued as one
// batch and runs them through a tbb::parallel_pipeline of `tokens` tokens: read + encode in
// parallel (TileJobHandler::EncodeTile, on any TBB thread), then write serially in submission
// order (WriteTile), which is what a TIFF needs (libtiff writes a file from one thread, and
// tiles land in the file in order). The batch grows when encoding falls behind, so small
// pyramid levels are encoded together with the next level-0 rows and all cores stay busy.
//
// Contract:
//   - Submit() and Drain() are called from one thread (the sink's caller). Submit() blocks
//     while `max_queued` jobs are waiting (the bound on how far the builder may run ahead:
//     rows announced but not yet encoded stay readable in the builder's cache).
//   - The first failing job stops the work: later jobs are dropped and every later Submit()
//     or Drain() returns that error. An exception thrown by the handler becomes an Internal
//     status.
//   - The destructor drops queued jobs, waits for the batch in progress, and joins.
//   - pending() counts jobs submitted and not yet written (or dropped): the writer's backlog.
// Memory: `tokens` encoded tiles at most (one buffer per token, reused), plus the queue of
// small job records.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <span>
#include <thread>
#include <vector>

#include "io/pyramid_sink.h"
#include "io/status.h"
#include "io/tile_grid_tracker.h"

namespace soffit {

struct TileJob {
  int level = 0;  // the writer's own level numbering
  int64_t col = 0;
  int64_t row = 0;
};

class TileJobHandler {
 public:
  virtual ~TileJobHandler() = default;
  // Reads and encodes one tile into `encoded` (a per-token buffer, reused). Called on many
  // threads at once.
  virtual Status EncodeTile(const TileJob& job, std::vector<uint8_t>* encoded) = 0;
  // Stores an encoded tile. Called on one thread at a time, in submission order.
  virtual Status WriteTile(const TileJob& job, const std::vector<uint8_t>& encoded) = 0;
};

class TileJobRunner {
 public:
  // `handler` must outlive the runner. tokens >= 1, max_queued >= 1.
  TileJobRunner(TileJobHandler* handler, int tokens, int64_t max_queued);
  ~TileJobRunner();
  TileJobRunner(const TileJobRunner&) = delete;
  TileJobRunner& operator=(const TileJobRunner&) = delete;

  Status Submit(std::span<const TileJob> jobs);
  // Waits until every submitted job is written (or one failed).
  Status Drain();
  // Jobs submitted and not yet written or dropped. Thread safe.
  int64_t pending() const { return pending_.load(std::memory_order_acquire); }

 private:
  struct Slot {
    TileJob job;
    std::vector<uint8_t> data;
    Status status;
  };

  void Run();
  Status RunBatch(const std::vector<TileJob>& batch);

  TileJobHandler* handler_;
  const int tokens_;
  const int64_t max_queued_;
  std::vector<Slot> slots_;  // one per token, touched only by the pipeline

  std::mutex mu_;
  std::condition_variable work_cv_;   // jobs queued, or stopping
  std::condition_variable space_cv_;  // queue drained below max_queued_, batch done, or error
  std::deque<TileJob> queue_;
  std::atomic<int64_t> pending_{0};
  bool busy_ = false;  // a batch is running
  bool stop_ = false;
  Status error_;
  std::thread thread_;
};

// A tile writer's TileReady(): grid tile (tx, ty) of `level` is final, so the output tiles it
// completes become jobs on `runner`; a grid tile no output uses is released at once. `ready`
// and `jobs` are the caller's reused scratch. Same threading as Submit().
Status SubmitCompletedTiles(const std::string& who, int level, int64_t tx, int64_t ty,
                            TileGridTracker* tracker, const LevelReader& reader,
                            TileJobRunner* runner, std::vector<OutputTile>* ready,
                            std::vector<TileJob>* jobs);

}  // namespace soffit
