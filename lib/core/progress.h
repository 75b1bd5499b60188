// Progress: how far a long piece of work is, for the person waiting on it.
//
// On a terminal: one line on stderr, rewritten in place at most ~8 times a second, with
// done/total, rate and time left. Otherwise (a log file, CI): a plain log line every few seconds.
// NO_COLOR is honoured (the terminal line is bold only when colour is allowed).
// Thread-safety: Advance may be called from any number of threads at once.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace hs {

// "layout 120/1449 (8.3%)  31.2 frames/s  0:42 left" — exposed for tests and for log lines.
std::string FormatProgress(const std::string& label, int64_t done, int64_t total,
                           double elapsed_seconds, const std::string& unit);

// "1:02:03" or "4:05" for seconds; "?" for a negative or non-finite value.
std::string FormatDuration(double seconds);

class Progress {
 public:
  enum class Mode { kAuto, kTerminal, kLog, kSilent };

  // `unit` names what is counted, plural ("frames").
  Progress(std::string label, int64_t total, std::string unit = "frames", Mode mode = Mode::kAuto);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void Advance(int64_t n = 1);
  // Ends the line (terminal) or logs the final count; idempotent.
  void Finish();

  int64_t done() const { return done_.load(); }

 private:
  void MaybeReport(bool force);

  std::string label_;
  std::string unit_;
  int64_t total_;
  Mode mode_;
  bool color_ = false;
  std::atomic<int64_t> done_{0};
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_report_;
  std::mutex mu_;
  bool finished_ = false;
  bool printed_ = false;
};

}  // namespace hs
