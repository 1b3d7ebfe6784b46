/// \file options.h
/// \brief COLMAP-style option structs: `bool Check() const` validates with these macros, which
/// record the failed expression and its value and return false; `CheckOptions(options)` runs
/// Check() and throws OptionError with that reason (the app then exits with status 2).
///
/// \code
///   struct VoxelOptions {
///     double leaf_size = 0.005;  ///< Voxel edge, metres.
///     bool Check() const { PUGS_CHECK_OPTION_GT(leaf_size, 0.0); return true; }
///   };
///   pugs::CheckOptions(options);  // throws "invalid option: leaf_size (-1) must be > 0"
/// \endcode
#pragma once

#include <sstream>
#include <string>

#include "pugs/core/error.h"

namespace pugs {
namespace internal {
inline thread_local std::string last_option_failure;

template <typename A, typename B>
bool RecordOptionFailure(const char* expr, const A& value, const char* op, const B& bound) {
  std::ostringstream msg;
  msg << expr << " (" << value << ") must be " << op << " " << bound;
  last_option_failure = msg.str();
  return false;
}
inline bool RecordOptionFailure(const std::string& what) {
  last_option_failure = what;
  return false;
}
}  // namespace internal

/// \brief Runs `options.Check()`; throws OptionError naming the first failed check.
template <typename Options>
void CheckOptions(const Options& options) {
  internal::last_option_failure.clear();
  if (!options.Check()) {
    throw OptionError("invalid option: " +
                      (internal::last_option_failure.empty() ? std::string("see --help") : internal::last_option_failure));
  }
}

}  // namespace pugs

#define PUGS_CHECK_OPTION_OP(a, op, b)                                                     \
  do {                                                                                     \
    if (!((a)op(b))) return ::pugs::internal::RecordOptionFailure(#a, (a), #op, (b));      \
  } while (0)
#define PUGS_CHECK_OPTION_GT(a, b) PUGS_CHECK_OPTION_OP(a, >, b)
#define PUGS_CHECK_OPTION_GE(a, b) PUGS_CHECK_OPTION_OP(a, >=, b)
#define PUGS_CHECK_OPTION_LT(a, b) PUGS_CHECK_OPTION_OP(a, <, b)
#define PUGS_CHECK_OPTION_LE(a, b) PUGS_CHECK_OPTION_OP(a, <=, b)
#define PUGS_CHECK_OPTION_NE(a, b) PUGS_CHECK_OPTION_OP(a, !=, b)
/// Checks an arbitrary condition; `what` says in words what must hold.
#define PUGS_CHECK_OPTION(cond, what)                                          \
  do {                                                                         \
    if (!(cond)) return ::pugs::internal::RecordOptionFailure(what);           \
  } while (0)
