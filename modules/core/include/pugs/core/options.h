/// \file options.h
/// \brief COLMAP-style option checks: `bool Check() const` uses these macros, which log the
/// failed expression and its value, then return false (the app then exits with status 2).
#pragma once

#include <iostream>
#include <sstream>

namespace pugs::internal {
template <typename A, typename B>
bool ReportOptionFailure(const char* expr, const A& value, const char* op, const B& bound) {
  std::ostringstream msg;
  msg << "invalid option: " << expr << " (" << value << ") must be " << op << " " << bound;
  std::cerr << "error: " << msg.str() << "\n";
  return false;
}
}  // namespace pugs::internal

#define PUGS_CHECK_OPTION_OP(a, op, b)                                          \
  do {                                                                          \
    if (!((a)op(b))) return ::pugs::internal::ReportOptionFailure(#a, (a), #op, (b)); \
  } while (0)
#define PUGS_CHECK_OPTION_GT(a, b) PUGS_CHECK_OPTION_OP(a, >, b)
#define PUGS_CHECK_OPTION_GE(a, b) PUGS_CHECK_OPTION_OP(a, >=, b)
#define PUGS_CHECK_OPTION_LT(a, b) PUGS_CHECK_OPTION_OP(a, <, b)
#define PUGS_CHECK_OPTION_LE(a, b) PUGS_CHECK_OPTION_OP(a, <=, b)
#define PUGS_CHECK_OPTION_NE(a, b) PUGS_CHECK_OPTION_OP(a, !=, b)
/// Checks an arbitrary condition; `what` says in words what must hold.
#define PUGS_CHECK_OPTION(cond, what)                                  \
  do {                                                                 \
    if (!(cond)) {                                                     \
      std::cerr << "error: invalid option: " << (what) << "\n";        \
      return false;                                                    \
    }                                                                  \
  } while (0)
