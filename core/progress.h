#pragma once

#include <chrono>
#include <cstddef>
#include <mutex>
#include <string>

namespace alper {

// Progress of a long job on stderr: a redrawn bar on a terminal, otherwise one
// line per 10 % (or per minute), each with the rate and an ETA. Thread-safe.
class Progress {
 public:
  Progress(std::string label, size_t total, bool enabled = true);
  ~Progress();
  void Tick(size_t n = 1);
  void Finish();
  // "1m05s", "3.2s"
  static std::string FormatDuration(double seconds);

 private:
  void Print(bool final_line);
  std::string label_;
  size_t total_, done_ = 0;
  bool enabled_, tty_, finished_ = false;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point start_, last_print_;
  std::mutex mutex_;
};

}  // namespace alper
