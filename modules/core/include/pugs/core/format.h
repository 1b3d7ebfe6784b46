/// \file format.h
/// \brief Numbers for people: the one short "%g" formatter used in log lines and reports.
#pragma once

#include <cstdio>
#include <string>

namespace pugs {

/// \brief `v` with `significant` significant digits, printf "%g" style ("0.00318", "1.2e+04").
inline std::string FormatNumber(double v, int significant = 6) {
  char buffer[48];
  std::snprintf(buffer, sizeof buffer, "%.*g", significant, v);
  return buffer;
}

}  // namespace pugs
