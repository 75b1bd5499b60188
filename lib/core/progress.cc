#include "lib/core/progress.h"

#include <cmath>
#include <cstdio>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "lib/core/logging.h"

namespace hs {
namespace {
constexpr double kTerminalInterval = 0.125;  // seconds between line rewrites
constexpr double kLogInterval = 5.0;         // seconds between log lines
}  // namespace

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const int64_t s = static_cast<int64_t>(std::llround(seconds));
  const int64_t h = s / 3600, m = (s / 60) % 60, sec = s % 60;
  if (h > 0) return fmt::format("{}:{:02}:{:02}", h, m, sec);
  return fmt::format("{}:{:02}", m, sec);
}

std::string FormatProgress(const std::string& label, int64_t done, int64_t total,
                           double elapsed_seconds, const std::string& unit) {
  std::string out = fmt::format("{} {}/{}", label, done, total);
  if (total > 0) out += fmt::format(" ({:.1f}%)", 100.0 * static_cast<double>(done) / total);
  if (elapsed_seconds > 0 && done > 0) {
    const double rate = static_cast<double>(done) / elapsed_seconds;
    out += fmt::format("  {:.3g} {}/s", rate, unit);
    if (total > done) out += "  " + FormatDuration((total - done) / rate) + " left";
  }
  return out;
}

Progress::Progress(std::string label, int64_t total, std::string unit, Mode mode)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total), mode_(mode) {
  if (mode_ == Mode::kAuto) mode_ = StderrIsTerminal() ? Mode::kTerminal : Mode::kLog;
  color_ = mode_ == Mode::kTerminal && UseColorOnStderr();
  start_ = last_report_ = std::chrono::steady_clock::now();
}

Progress::~Progress() { Finish(); }

void Progress::Advance(int64_t n) {
  done_.fetch_add(n);
  MaybeReport(false);
}

void Progress::MaybeReport(bool force) {
  if (mode_ == Mode::kSilent) return;
  const auto now = std::chrono::steady_clock::now();
  std::unique_lock lock(mu_, std::try_to_lock);
  if (!lock.owns_lock() && !force) return;  // another thread is reporting right now
  if (!lock.owns_lock()) lock.lock();
  const double since = std::chrono::duration<double>(now - last_report_).count();
  const double interval = mode_ == Mode::kTerminal ? kTerminalInterval : kLogInterval;
  if (!force && since < interval) return;
  last_report_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const std::string line = FormatProgress(label_, done_.load(), total_, elapsed, unit_);
  if (mode_ == Mode::kTerminal) {
    std::fprintf(stderr, "\r\033[K%s%s%s", color_ ? "\033[1m" : "", line.c_str(),
                 color_ ? "\033[0m" : "");
    std::fflush(stderr);
    printed_ = true;
  } else {
    spdlog::info("{}", line);
  }
}

void Progress::Finish() {
  {
    std::lock_guard lock(mu_);
    if (finished_) return;
    finished_ = true;
  }
  if (mode_ == Mode::kSilent) return;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const std::string line = FormatProgress(label_, done_.load(), total_, elapsed, unit_);
  if (mode_ == Mode::kTerminal) {
    std::fprintf(stderr, "\r\033[K%s\n", line.c_str());
    std::fflush(stderr);
  } else if (done_.load() > 0) {
    spdlog::info("{}", line);
  }
}

}  // namespace hs
