/// \file log.h
/// \brief Console output in the style of PCL's tools: highlighted stage starts, values,
/// warnings, and `[done, 12.3 ms : 81234 points]` timing lines. Everything goes to stderr so
/// stdout stays free for data.
#pragma once

#include <chrono>
#include <cstddef>
#include <string>

namespace pugs {

enum class Verbosity { kQuiet = 0, kNormal = 1, kVerbose = 2 };

void SetVerbosity(Verbosity verbosity);
Verbosity GetVerbosity();

void LogInfo(const std::string& message);      ///< Normal informational line.
void LogVerbose(const std::string& message);   ///< Only with -v.
void LogHighlight(const std::string& message); ///< Start of a stage ("Loading x.pcd ").
void LogWarn(const std::string& message);      ///< Always shown unless -q.
void LogError(const std::string& message);     ///< Always shown: "error: <message>".

/// \brief Wall-clock stopwatch (PCL's TicToc).
class TicToc {
 public:
  TicToc() { Tic(); }
  void Tic() { start_ = std::chrono::steady_clock::now(); }
  /// \brief Milliseconds since the last Tic().
  double TocMs() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_)
        .count();
  }
  /// \brief Logs `[done, <ms> ms : <count> <what>]`.
  void LogDone(std::size_t count, const std::string& what) const;

 private:
  std::chrono::steady_clock::time_point start_;
};

/// \brief Progress of a long loop: one updating line on a TTY, periodic plain lines
/// otherwise (at most one per `plain_interval_s`), nothing when quiet.
class ProgressReporter {
 public:
  ProgressReporter(std::string label, std::size_t total, double plain_interval_s = 10.0);
  ~ProgressReporter();
  /// \brief Reports `done` of `total` items, with optional extra text (for example a loss).
  void Update(std::size_t done, const std::string& extra = "");
  /// \brief Ends the line (called by the destructor if not called before).
  void Finish();

 private:
  std::string label_;
  std::size_t total_;
  double plain_interval_s_;
  bool tty_;
  bool finished_ = false;
  bool printed_ = false;
  std::chrono::steady_clock::time_point start_, last_print_;
};

}  // namespace pugs
