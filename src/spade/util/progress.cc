#include "spade/util/progress.h"

#include <unistd.h>

#include <cmath>
#include <sstream>

namespace spade {
namespace {

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long long s = static_cast<long long>(seconds + 0.5);
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof(buf), "%lld:%02lld:%02lld", s / 3600, (s / 60) % 60, s % 60);
  } else {
    std::snprintf(buf, sizeof(buf), "%02lld:%02lld", s / 60, s % 60);
  }
  return buf;
}

}  // namespace

ProgressBar::ProgressBar(std::string label, long long total, std::string unit, std::FILE* stream)
    : label_(std::move(label)),
      total_(total),
      unit_(std::move(unit)),
      stream_(stream),
      terminal_(StreamIsTerminal(stream)),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

ProgressBar::~ProgressBar() { Finish(); }

bool ProgressBar::StreamIsTerminal(std::FILE* stream) {
  return stream != nullptr && ::isatty(::fileno(stream)) == 1;
}

void ProgressBar::Advance(long long n) {
  done_ += n;
  Draw(false);
}

void ProgressBar::AdvanceFailed(long long n) {
  failed_ += n;
  Advance(n);
}

void ProgressBar::SetSuffix(const std::string& suffix) { suffix_ = suffix; }

std::string ProgressBar::Render() const {
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const long long succeeded = done_ - failed_;
  const double rate = elapsed > 0 ? succeeded / elapsed : 0.0;  // of the items that succeeded
  const double item_rate = elapsed > 0 ? done_ / elapsed : 0.0;  // all items, for the ETA
  std::ostringstream line;
  line << label_ << " ";
  if (total_ > 0) {
    const double frac = std::min(1.0, static_cast<double>(done_) / total_);
    if (terminal_) {
      const int width = 24;
      const int filled = static_cast<int>(frac * width);
      line << "[" << std::string(filled, '#') << std::string(width - filled, '.') << "] ";
    }
    char pct[16];
    std::snprintf(pct, sizeof(pct), "%3.0f%%", frac * 100.0);
    line << pct << " " << done_ << "/" << total_;
  } else {
    line << done_;
  }
  if (failed_ > 0) line << " (" << failed_ << " failed)";
  if (succeeded > 0 || failed_ == 0) {
    char r[64];
    std::snprintf(r, sizeof(r), " %.2f %s/s", rate, unit_.c_str());
    line << r;
  }
  line << " elapsed " << FormatDuration(elapsed);
  if (total_ > 0) {
    const double eta = item_rate > 0 ? (total_ - done_) / item_rate : NAN;
    line << " ETA " << FormatDuration(eta);
  }
  if (!suffix_.empty()) line << " " << suffix_;
  return line.str();
}

void ProgressBar::Draw(bool force) {
  if (stream_ == nullptr) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_draw_).count();
  if (terminal_) {
    if (!force && since < 0.1) return;
    std::fprintf(stream_, "\r\033[K%s", Render().c_str());
  } else {
    if (!force && since < plain_interval_s) return;
    if (force && drawn_done_ == done_) return;
    std::fprintf(stream_, "%s\n", Render().c_str());
    drawn_done_ = done_;
  }
  std::fflush(stream_);
  last_draw_ = now;
}

void ProgressBar::Finish() {
  if (finished_) return;
  finished_ = true;
  Draw(true);
  if (terminal_ && stream_ != nullptr) {
    std::fprintf(stream_, "\n");
    std::fflush(stream_);
  }
}

}  // namespace spade
