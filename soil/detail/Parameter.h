#pragma once
// A settings field's one definition as a parameter: its scene key, the interval of values that
// mean something and their unit. The scene loader reads a key with it and the library's validate()
// functions check a field with it, so the two can never disagree about what is allowed.
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <string>

namespace soil {

/// The interval a number must lie in, and its unit, for the check and the message.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool loOpen = true;
  bool hiOpen = true;
  const char* unit = "";

  bool contains(double v) const {
    if (!std::isfinite(v)) return false;
    const bool aboveLo = loOpen ? v > lo : v >= lo;
    const bool belowHi = hiOpen ? v < hi : v <= hi;
    return aboveLo && belowHi;
  }
  /// "a positive finite number (kg/m^3)", "a number in [0, 0.5) (-)", ...
  std::string describe() const {
    const double inf = std::numeric_limits<double>::infinity();
    std::string d;
    if (lo == 0.0 && loOpen && hi == inf)
      d = "a positive finite number";
    else if (lo == 0.0 && !loOpen && hi == inf)
      d = "a finite number >= 0";
    else if (lo == -inf && hi == inf)
      d = "a finite number";
    else
      d = std::string("a number in ") + (loOpen ? "(" : "[") + text(lo) + ", " + text(hi) +
          (hiOpen ? ")" : "]");
    if (*unit) d += std::string(" (") + unit + ")";
    return d;
  }
  /// A number as messages print it (10 significant digits).
  static std::string text(double v) {
    std::ostringstream s;
    s << std::setprecision(10) << v;
    return s.str();
  }
};

constexpr Range finiteRange(const char* unit) {
  return {-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(), true, true,
          unit};
}
constexpr Range positiveRange(const char* unit) {
  return {0.0, std::numeric_limits<double>::infinity(), true, true, unit};
}
constexpr Range nonNegativeRange(const char* unit) {
  return {0.0, std::numeric_limits<double>::infinity(), false, true, unit};
}
constexpr Range intervalRange(double lo, bool loOpen, double hi, bool hiOpen, const char* unit) {
  return {lo, hi, loOpen, hiOpen, unit};
}

/// A number field: its key in its scene table and its range.
struct Parameter {
  const char* key;
  Range range;
};

/// An integer field: its key, its inclusive bounds and their unit.
struct IntParameter {
  const char* key;
  int lo;
  int hi;
  const char* unit;
};

/// Empty when v is in p's range, else "table.key: expected ..., got v".
inline std::string check(const Parameter& p, double v, const std::string& table) {
  if (p.range.contains(v)) return {};
  return table + "." + p.key + ": expected " + p.range.describe() + ", got " + Range::text(v);
}
inline std::string check(const IntParameter& p, int v, const std::string& table) {
  if (v >= p.lo && v <= p.hi) return {};
  return table + "." + p.key + ": expected an integer in [" + std::to_string(p.lo) + ", " +
         std::to_string(p.hi) + "] (" + p.unit + "), got " + std::to_string(v);
}

}  // namespace soil
