// Progress of long work, as users see it: stage name, done/total, rate and ETA.
//
// On a terminal the line is redrawn in place (at most ten times a second); otherwise (CI logs,
// pipes) a plain line is printed at every tenth of the work or every 15 seconds, whichever
// comes first, from the third second on (short work prints only its closing line).
// `Progress::SetQuiet(true)` silences every reporter in the process (--quiet). Output goes to
// stderr so stdout stays clean for machine-readable results (--json).
//
// Thread safety: Advance() may be called from any number of threads at once (an atomic add;
// drawing happens on whichever thread wins a try-lock, so workers never wait on the terminal).
// Construct and Finish() on one thread.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace soffit {

class Progress {
 public:
  Progress(std::string stage, int64_t total, std::string unit = "");
  ~Progress();  // finishes if Finish() was not called
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void Advance(int64_t n = 1);
  // For work whose size is learnt on the way (a stage that plans before it works): replaces
  // the total the ETA and percentage are computed from. Safe alongside Advance().
  void SetTotal(int64_t total);
  int64_t total() const { return total_.load(std::memory_order_relaxed); }
  // Prints the closing line: stage, total done, elapsed time and mean rate.
  void Finish();

  int64_t done() const { return done_.load(std::memory_order_relaxed); }
  double elapsed_seconds() const;

  static void SetQuiet(bool quiet);
  static bool quiet();

 private:
  void Draw(bool final_line);

  std::string stage_;
  std::string unit_;
  std::atomic<int64_t> total_;
  std::atomic<int64_t> done_{0};
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
  int64_t last_drawn_done_ = 0;
  bool tty_;
  bool finished_ = false;
  std::mutex draw_mutex_;
};

// "1.5 GiB", "730 MiB": for summaries and errors.
std::string FormatBytes(double bytes);
// "2 m 05 s", "0.8 s".
std::string FormatDuration(double seconds);

}  // namespace soffit
