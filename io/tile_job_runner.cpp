#include "io/tile_job_runner.h"

#include <tbb/parallel_pipeline.h>

#include <algorithm>
#include <atomic>
#include <exception>

namespace soffit {

TileJobRunner::TileJobRunner(TileJobHandler* handler, int tokens, int64_t max_queued)
    : handler_(handler),
      tokens_(std::max(1, tokens)),
      max_queued_(std::max<int64_t>(1, max_queued)),
      slots_(static_cast<size_t>(tokens_)) {
  thread_ = std::thread([this] { Run(); });
}

TileJobRunner::~TileJobRunner() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
    queue_.clear();
  }
  work_cv_.notify_all();
  thread_.join();
}

Status TileJobRunner::Submit(std::span<const TileJob> jobs) {
  size_t next = 0;
  std::unique_lock<std::mutex> lock(mu_);
  while (next < jobs.size()) {
    space_cv_.wait(
        lock, [&] { return !error_.ok() || static_cast<int64_t>(queue_.size()) < max_queued_; });
    if (!error_.ok()) return error_;
    while (next < jobs.size() && static_cast<int64_t>(queue_.size()) < max_queued_) {
      queue_.push_back(jobs[next++]);
      pending_.fetch_add(1, std::memory_order_acq_rel);
    }
    work_cv_.notify_one();
  }
  return error_;
}

Status TileJobRunner::Drain() {
  std::unique_lock<std::mutex> lock(mu_);
  space_cv_.wait(lock, [&] { return !error_.ok() || (queue_.empty() && !busy_); });
  return error_;
}

void TileJobRunner::Run() {
  std::vector<TileJob> batch;
  while (true) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      work_cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (stop_) {
        pending_.store(0, std::memory_order_release);
        return;
      }
      batch.assign(queue_.begin(), queue_.end());
      queue_.clear();
      busy_ = true;
    }
    // The queue has room again: let the builder go on while this batch is encoded.
    space_cv_.notify_all();
    Status status;
    try {
      status = RunBatch(batch);
    } catch (const std::exception& e) {
      status = Status::Internal(std::string("tile writer: ") + e.what());
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      busy_ = false;
      if (!status.ok() && error_.ok()) {
        error_ = status;
        queue_.clear();
      }
      // Jobs of a failed batch that never ran, and dropped ones, are no backlog.
      if (!error_.ok()) pending_.store(0, std::memory_order_release);
    }
    space_cv_.notify_all();
  }
}

Status TileJobRunner::RunBatch(const std::vector<TileJob>& batch) {
  size_t next = 0;
  Status first_error;               // written by the last stage only
  std::atomic<bool> failed{false};  // set by the last stage, read by the first
  // Slot i % tokens is free when job i enters: at most tokens jobs are in flight and they
  // leave the (in-order) last stage in submission order.
  tbb::parallel_pipeline(
      static_cast<size_t>(tokens_),
      tbb::make_filter<void, Slot*>(tbb::filter_mode::serial_in_order,
                                    [&](tbb::flow_control& fc) -> Slot* {
                                      if (next == batch.size() || failed) {
                                        fc.stop();
                                        return nullptr;
                                      }
                                      Slot* slot = &slots_[next % slots_.size()];
                                      slot->job = batch[next++];
                                      slot->status = Status::Ok();
                                      return slot;
                                    }) &
          tbb::make_filter<Slot*, Slot*>(tbb::filter_mode::parallel,
                                         [&](Slot* slot) {
                                           slot->status =
                                               handler_->EncodeTile(slot->job, &slot->data);
                                           return slot;
                                         }) &
          tbb::make_filter<Slot*, void>(tbb::filter_mode::serial_in_order, [&](Slot* slot) {
            if (failed) return;
            Status status = slot->status;
            if (status.ok()) status = handler_->WriteTile(slot->job, slot->data);
            if (!status.ok()) {
              first_error = status;
              failed = true;
              return;
            }
            pending_.fetch_sub(1, std::memory_order_acq_rel);
          }));
  return first_error;
}

Status SubmitCompletedTiles(const std::string& who, int level, int64_t tx, int64_t ty,
                            TileGridTracker* tracker, const LevelReader& reader,
                            TileJobRunner* runner, std::vector<OutputTile>* ready,
                            std::vector<TileJob>* jobs) {
  ready->clear();
  bool unused = false;
  SOFFIT_RETURN_IF_ERROR(tracker->GridTileReady(who, level, tx, ty, ready, &unused));
  // A grid tile no output reads (below the one-tile level, say) is free at once.
  if (unused) reader.Release(level, tx, ty);
  if (ready->empty()) return Status::Ok();
  jobs->clear();
  for (const OutputTile& t : *ready) jobs->push_back({t.output, t.col, t.row});
  return runner->Submit(*jobs);
}

}  // namespace soffit
