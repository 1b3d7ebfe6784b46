#include "pugs/core/log.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <iostream>
#include <mutex>
#include <sstream>

namespace pugs {
namespace {
std::atomic<Verbosity> g_verbosity{Verbosity::kNormal};
std::mutex g_output_mutex;

void Emit(const std::string& text) {
  std::lock_guard<std::mutex> lock(g_output_mutex);
  std::cerr << text << std::flush;
}

std::string FormatDuration(double seconds) {
  char buffer[32];
  if (seconds < 60) {
    std::snprintf(buffer, sizeof(buffer), "%.0fs", seconds);
  } else if (seconds < 3600) {
    std::snprintf(buffer, sizeof(buffer), "%dm%02ds", static_cast<int>(seconds) / 60,
                  static_cast<int>(seconds) % 60);
  } else {
    std::snprintf(buffer, sizeof(buffer), "%dh%02dm", static_cast<int>(seconds) / 3600,
                  (static_cast<int>(seconds) / 60) % 60);
  }
  return buffer;
}
}  // namespace

void SetVerbosity(Verbosity verbosity) { g_verbosity = verbosity; }
Verbosity GetVerbosity() { return g_verbosity; }

void LogInfo(const std::string& message) {
  if (g_verbosity >= Verbosity::kNormal) Emit(message + "\n");
}
void LogVerbose(const std::string& message) {
  if (g_verbosity >= Verbosity::kVerbose) Emit(message + "\n");
}
void LogHighlight(const std::string& message) {
  if (g_verbosity >= Verbosity::kNormal) Emit("> " + message + "\n");
}
void LogWarn(const std::string& message) {
  if (g_verbosity >= Verbosity::kNormal) Emit("warning: " + message + "\n");
}
void LogError(const std::string& message) { Emit("error: " + message + "\n"); }

void TicToc::LogDone(std::size_t count, const std::string& what) const {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.1f", TocMs());
  std::ostringstream line;
  line << "  [done, " << buffer << " ms : " << count << " " << what << "]";
  LogInfo(line.str());
}

ProgressReporter::ProgressReporter(std::string label, std::size_t total, double plain_interval_s)
    : label_(std::move(label)),
      total_(total),
      plain_interval_s_(plain_interval_s),
      tty_(::isatty(STDERR_FILENO) == 1),
      start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

ProgressReporter::~ProgressReporter() { Finish(); }

void ProgressReporter::Update(std::size_t done, const std::string& extra) {
  if (finished_ || g_verbosity < Verbosity::kNormal) return;
  const auto now = std::chrono::steady_clock::now();
  const double since_print = std::chrono::duration<double>(now - last_print_).count();
  const bool last = done >= total_;
  if (tty_ ? (since_print < 0.1 && !last) : (since_print < plain_interval_s_ && !last)) return;
  last_print_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double fraction = total_ > 0 ? static_cast<double>(done) / total_ : 1.0;
  std::ostringstream line;
  line << label_ << " " << done << "/" << total_ << " (" << static_cast<int>(100 * fraction)
       << "%)";
  if (!extra.empty()) line << " " << extra;
  line << " elapsed " << FormatDuration(elapsed);
  if (fraction > 0 && !last) line << " eta " << FormatDuration(elapsed * (1 - fraction) / fraction);
  printed_ = true;
  if (tty_) {
    Emit("\r\033[K" + line.str());
  } else {
    Emit(line.str() + "\n");
  }
}

void ProgressReporter::Finish() {
  if (finished_) return;
  finished_ = true;
  if (tty_ && printed_) Emit("\n");
}

}  // namespace pugs
