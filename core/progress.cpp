#include "alper/core/progress.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>

namespace alper {

Progress::Progress(std::string label, size_t total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled && total > 0),
      tty_(::isatty(STDERR_FILENO) != 0), start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

Progress::~Progress() { Finish(); }

std::string Progress::FormatDuration(double s) {
  char buf[32];
  if (!std::isfinite(s)) return "?";
  // Per-item times of fast runs are milliseconds: "0.0s/item" told nothing.
  if (s <= 0) std::snprintf(buf, sizeof buf, "0s");
  else if (s < 0.01) std::snprintf(buf, sizeof buf, "%.2fms", 1e3 * s);
  else if (s < 1) std::snprintf(buf, sizeof buf, "%.0fms", 1e3 * s);
  else if (s < 60) std::snprintf(buf, sizeof buf, "%.1fs", s);
  else if (s < 3600) std::snprintf(buf, sizeof buf, "%dm%02ds", int(s) / 60, int(s) % 60);
  else std::snprintf(buf, sizeof buf, "%dh%02dm", int(s) / 3600, (int(s) / 60) % 60);
  return buf;
}

void Progress::Tick(size_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  done_ += n;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  const int decile = static_cast<int>(10 * done_ / total_);
  const double since = std::chrono::duration<double>(now - last_print_).count();
  if (tty_ ? since > 0.2 || done_ == total_ : decile != last_decile_ || since > 60) {
    last_decile_ = decile;
    last_print_ = now;
    Print(false);
  }
}

void Progress::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!enabled_ || finished_) return;
  finished_ = true;
  Print(true);
}

void Progress::Print(bool final_line) {
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = done_ > 0 ? elapsed / done_ : NAN;
  const double eta = done_ > 0 ? rate * (total_ - done_) : NAN;
  const int pct = static_cast<int>(100 * done_ / total_);
  std::string bar;
  if (tty_) {
    const int filled = pct / 5;
    bar = "[" + std::string(filled, '#') + std::string(20 - filled, '.') + "] ";
  }
  char line[256];
  std::snprintf(line, sizeof line, "%s: %s%zu/%zu (%d%%) %s, %s/item, ETA %s", label_.c_str(),
                bar.c_str(), done_, total_, pct, FormatDuration(elapsed).c_str(),
                FormatDuration(rate).c_str(), final_line ? "0s" : FormatDuration(eta).c_str());
  std::fprintf(stderr, tty_ ? "\r%s%s" : "%s%s", line, (tty_ && !final_line) ? "" : "\n");
  std::fflush(stderr);
}

}  // namespace alper
