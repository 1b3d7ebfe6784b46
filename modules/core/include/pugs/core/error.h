/// \file error.h
/// \brief The error tiers of pugs (as in COLMAP): bad options, bad data, broken invariants.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>

namespace pugs {

/// \brief User input to an option was invalid. Apps exit with status 2.
class OptionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// \brief A file is missing, unreadable or malformed, or an output cannot be written.
/// Apps exit with status 1. The message always starts with the file it concerns.
class DataError : public std::runtime_error {
 public:
  DataError(const std::filesystem::path& file, const std::string& problem)
      : std::runtime_error(file.string() + ": " + problem), file_(file) {}
  /// \brief A data error that concerns no single file (for example mismatched inputs).
  explicit DataError(const std::string& problem) : std::runtime_error(problem) {}
  const std::filesystem::path& file() const { return file_; }

 private:
  std::filesystem::path file_;
};

}  // namespace pugs
