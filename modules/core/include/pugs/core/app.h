/// \file app.h
/// \brief The skeleton every `pugs_<verb>` program shares: CLI11 parsing with PCL-style
/// single-dash long options accepted too, `--help`, `--help-md`, `--version`, `-q/-v`,
/// `--threads`, exit codes (0 ok, 1 bad data or I/O, 2 bad options) and one-line errors.
///
/// \code
///   pugs::App app({"pugs_info", "Describe a PCD, PLY or scene.", "pugs_info INPUT [options]",
///                  "pugs_info samples/scenes/pugs_mug_0001"});
///   std::string input;
///   app.cli().add_option("input", input, "File or scene folder")->required();
///   return app.Run(argc, argv, [&] { ... throw pugs::DataError(path, "bad header"); });
/// \endcode
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <string>

namespace pugs {

/// \brief Version string: project version and git hash of the build.
std::string VersionString();

struct AppInfo {
  std::string name;     ///< Program name, `pugs_<verb>`.
  std::string purpose;  ///< One-line purpose, printed first in --help.
  std::string usage;    ///< Usage line, e.g. "pugs_convert INPUT OUTPUT [options]".
  std::string example;  ///< One example command line.
};

class App {
 public:
  explicit App(AppInfo info);
  /// \brief The CLI11 parser; bind options straight to option-struct fields.
  CLI::App& cli() { return cli_; }
  /// \brief Threads requested with --threads (0 = all cores).
  int threads() const { return threads_; }
  /// \brief Parses argv and runs `body`. Maps exceptions to exit codes and one-line errors:
  /// CLI11 parse errors and OptionError -> 2, DataError and other exceptions -> 1.
  int Run(int argc, char** argv, const std::function<void()>& body);
  /// \brief The option reference as Markdown (what --help-md prints).
  std::string HelpMarkdown() const;

 private:
  AppInfo info_;
  CLI::App cli_;
  int threads_ = 0;
  bool help_md_ = false;  // handled before parsing; declared so --help lists it
  bool quiet_ = false;
  bool verbose_ = false;
};

}  // namespace pugs
