// Progress reporting for long commands. On a terminal: one redrawn line with a bar, count, rate and ETA.
// Otherwise (logs, CI): a plain line at most every `plain_interval_s` seconds and at the end.
#pragma once

#include <chrono>
#include <cstdio>
#include <string>

namespace spade {

class ProgressBar {
 public:
  // total: number of work items (0 = unknown); unit: what one item is ("frame", "step").
  ProgressBar(std::string label, long long total, std::string unit = "it", std::FILE* stream = stderr);
  ~ProgressBar();

  void Advance(long long n = 1);
  // n items done that failed: they count towards the total and the ETA, not towards the rate (items/s of the
  // items that succeeded; not shown while none has), and the line says how many failed.
  void AdvanceFailed(long long n = 1);
  // Extra text shown after the bar (for example "loss 0.123").
  void SetSuffix(const std::string& suffix);
  void Finish();

  // Exposed for tests: the line that would be drawn now.
  std::string Render() const;

  static bool StreamIsTerminal(std::FILE* stream);
  double plain_interval_s = 5.0;

 private:
  void Draw(bool force);

  std::string label_;
  long long total_;
  std::string unit_;
  std::FILE* stream_;
  bool terminal_;
  bool finished_ = false;
  long long done_ = 0;    // items done, failed ones included
  long long failed_ = 0;  // of done_, the failed ones
  long long drawn_done_ = -1;  // done_ at the last plain-text line (no repeat at Finish)
  std::string suffix_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace spade
