#include "pugs/core/app.h"

#include <omp.h>
#include <pcl/console/print.h>
#include <tbb/global_control.h>

#include <cctype>
#include <iostream>
#include <memory>
#include <sstream>
#include <vector>

#include "pugs/core/error.h"
#include "pugs/core/log.h"

#ifndef PUGS_VERSION
#define PUGS_VERSION "0.0.0"
#endif
#ifndef PUGS_GIT_HASH
#define PUGS_GIT_HASH "unknown"
#endif

namespace pugs {
namespace {

bool LooksLikeNumber(const std::string& token) {
  if (token.size() < 2) return false;
  const char c = token[1];
  return std::isdigit(static_cast<unsigned char>(c)) || c == '.';
}

// PCL's tools take single-dash long options (-leaf 0.01); CLI11 wants --leaf. Rewrite
// "-word" (more than one letter, not a negative number) to "--word" so both work.
std::vector<std::string> NormaliseArguments(int argc, char** argv) {
  std::vector<std::string> args;
  args.reserve(argc);
  for (int i = 1; i < argc; ++i) {
    std::string token = argv[i];
    if (token.size() > 2 && token[0] == '-' && token[1] != '-' && !LooksLikeNumber(token)) {
      token = "-" + token;
    }
    args.push_back(std::move(token));
  }
  return args;
}

}  // namespace

std::string VersionString() {
  return std::string(PUGS_VERSION) + " (git " + PUGS_GIT_HASH + ")";
}

App::App(AppInfo info) : info_(std::move(info)), cli_(info_.purpose, info_.name) {
  cli_.option_defaults()->always_capture_default();
  std::string footer = "Syntax: " + info_.usage;
  if (!info_.example.empty()) footer += "\nExample:\n  " + info_.example + "\n";
  cli_.footer(footer);
  cli_.set_version_flag("--version", info_.name + " " + VersionString());
  cli_.add_flag("--help-md", help_md_, "Print this help as Markdown (for the README) and exit");
  cli_.add_flag("-q,--quiet", quiet_, "Print only errors");
  cli_.add_flag("-v,--verbose", verbose_, "Print more detail");
  cli_.add_option("--threads", threads_, "Worker threads (0 = all cores)")
      ->check(CLI::NonNegativeNumber);
}

std::string App::HelpMarkdown() const {
  std::ostringstream md;
  md << "### `" << info_.name << "`\n\n" << info_.purpose << "\n\n```\n" << info_.usage
     << "\n```\n\n";
  md << "| option | description | default |\n|---|---|---|\n";
  for (const CLI::Option* option : cli_.get_options()) {
    std::string name = option->get_name(false, true);
    if (name.empty()) continue;
    std::string description = option->get_description();
    for (auto& ch : description)
      if (ch == '\n' || ch == '|') ch = ' ';
    md << "| `" << name << "` | " << description << " | "
       << (option->get_default_str().empty() ? "" : "`" + option->get_default_str() + "`")
       << " |\n";
  }
  if (!info_.example.empty()) md << "\nExample:\n\n```sh\n" << info_.example << "\n```\n";
  return md.str();
}

int App::Run(int argc, char** argv, const std::function<void()>& body) {
  std::vector<std::string> args = NormaliseArguments(argc, argv);
  for (const auto& a : args) {
    if (a == "--help-md") {
      std::cout << HelpMarkdown();
      return 0;
    }
  }
  try {
    std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 wants it reversed
    cli_.parse(reversed);
  } catch (const CLI::CallForHelp&) {
    std::cout << cli_.help();
    return 0;
  } catch (const CLI::CallForAllHelp&) {
    std::cout << cli_.help("", CLI::AppFormatMode::All);
    return 0;
  } catch (const CLI::CallForVersion&) {
    std::cout << cli_.version() << "\n";
    return 0;
  } catch (const CLI::ParseError& e) {
    LogError(info_.name + ": " + e.what() + " (see " + info_.name + " --help)");
    return 2;
  }
  SetVerbosity(quiet_ ? Verbosity::kQuiet : (verbose_ ? Verbosity::kVerbose : Verbosity::kNormal));
  // PCL's own console output would duplicate (and garble) our one-line errors.
  pcl::console::setVerbosityLevel(verbose_ ? pcl::console::L_WARN : pcl::console::L_ALWAYS);
  std::unique_ptr<tbb::global_control> thread_limit;
  if (threads_ > 0) {
    thread_limit = std::make_unique<tbb::global_control>(
        tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads_));
    omp_set_num_threads(threads_);
  }
  try {
    body();
  } catch (const OptionError& e) {
    LogError(info_.name + ": " + e.what());
    return 2;
  } catch (const CLI::Error& e) {
    LogError(info_.name + ": " + e.what());
    return 2;
  } catch (const DataError& e) {
    LogError(e.what());
    return 1;
  } catch (const std::exception& e) {
    LogError(info_.name + ": " + e.what());
    return 1;
  }
  return 0;
}

}  // namespace pugs
