#include "io/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace soffit {
namespace {

std::atomic<bool> g_quiet{false};

}  // namespace

void Progress::SetQuiet(bool quiet) { g_quiet = quiet; }
bool Progress::quiet() { return g_quiet; }

Progress::Progress(std::string stage, int64_t total, std::string unit)
    : stage_(std::move(stage)),
      unit_(std::move(unit)),
      total_(total),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_),
      tty_(::isatty(STDERR_FILENO) != 0) {}

Progress::~Progress() {
  if (!finished_) Finish();
}

double Progress::elapsed_seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::Advance(int64_t n) {
  const int64_t now_done = done_.fetch_add(n, std::memory_order_relaxed) + n;
  if (g_quiet) return;
  std::unique_lock lock(draw_mutex_, std::try_to_lock);
  if (!lock.owns_lock()) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_draw_).count();
  bool due;
  if (tty_) {
    due = since >= 0.1;
  } else {
    // Plain lines land in logs: none for work that ends within a few seconds, then one per
    // tenth of the work or every 15 seconds.
    const int64_t step = std::max<int64_t>(1, total() / 10);
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    due = elapsed >= 3.0 && (now_done / step != last_drawn_done_ / step || since >= 15.0);
  }
  if (!due) return;
  last_draw_ = now;
  last_drawn_done_ = now_done;
  Draw(false);
}

void Progress::SetTotal(int64_t total) { total_.store(total, std::memory_order_relaxed); }

void Progress::Finish() {
  if (finished_) return;
  finished_ = true;
  if (g_quiet) return;
  std::lock_guard lock(draw_mutex_);
  Draw(true);
}

void Progress::Draw(bool final_line) {
  const int64_t d = done();
  const double t = elapsed_seconds();
  const double rate = t > 0 ? d / t : 0;
  const std::string unit = unit_.empty() ? "" : " " + unit_;
  char rate_text[64];
  std::snprintf(rate_text, sizeof rate_text, "%.1f%s/s", rate, unit.c_str());
  if (final_line) {
    std::fprintf(stderr, "%s%s: %lld%s in %s (%s)\n", tty_ ? "\r\033[K" : "", stage_.c_str(),
                 static_cast<long long>(d), unit.c_str(), FormatDuration(t).c_str(), rate_text);
    return;
  }
  const int64_t total = this->total();
  const double frac = total > 0 ? std::min(1.0, static_cast<double>(d) / total) : 0.0;
  const double eta = rate > 0 && total > d ? (total - d) / rate : 0.0;
  if (tty_) {
    constexpr int kBar = 28;
    const int filled = static_cast<int>(frac * kBar);
    std::string bar(filled, '#');
    bar.append(kBar - filled, '.');
    std::fprintf(stderr, "\r\033[K%s [%s] %lld/%lld%s %s ETA %s", stage_.c_str(), bar.c_str(),
                 static_cast<long long>(d), static_cast<long long>(total), unit.c_str(), rate_text,
                 FormatDuration(eta).c_str());
  } else {
    std::fprintf(stderr, "%s: %lld/%lld%s (%.0f%%), %s, ETA %s\n", stage_.c_str(),
                 static_cast<long long>(d), static_cast<long long>(total), unit.c_str(), frac * 100,
                 rate_text, FormatDuration(eta).c_str());
  }
  std::fflush(stderr);
}

std::string FormatBytes(double bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int u = 0;
  while (bytes >= 1024 && u < 4) {
    bytes /= 1024;
    ++u;
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, u == 0 ? "%.0f %s" : "%.1f %s", bytes, units[u]);
  return buf;
}

std::string FormatDuration(double seconds) {
  char buf[32];
  if (seconds < 60) {
    std::snprintf(buf, sizeof buf, "%.1f s", seconds);
  } else if (seconds < 3600) {
    const int s = static_cast<int>(std::round(seconds));
    std::snprintf(buf, sizeof buf, "%d m %02d s", s / 60, s % 60);
  } else {
    const int m = static_cast<int>(std::round(seconds / 60));
    std::snprintf(buf, sizeof buf, "%d h %02d m", m / 60, m % 60);
  }
  return buf;
}

}  // namespace soffit
