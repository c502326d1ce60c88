#pragma once
// The mass ledger: soil mass is grid mass + particle mass + what left the domain, and it is
// conserved to rounding. Every stage that moves mass out of the grid (into particles, off the
// edge) books it here; check() compares the books with the initial total.
//
// ExactSum keeps the grid's total without visiting the grid: every cell's mass is added to it
// exactly once and taken back exactly when the cell changes, so the total costs O(1) per transfer
// and per step, whatever the site's size (docs/scaling.md), and is the exact sum rounded once.
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

namespace soil {

/// Exact sum of doubles: a two's-complement fixed-point integer wide enough for every finite
/// double (bit 0 weighs 2^-1074, the smallest subnormal; the largest double's top bit is bit 2097)
/// plus 78 bits of carry room. Adding a value and subtracting it again leaves no trace, so the
/// value() after any sequence of operations is the exact sum of what is held, correctly rounded
/// (to nearest, ties to even): it does not depend on the order of the operations. Non-finite
/// values are counted apart; value() is NaN while one is held.
class ExactSum {
 public:
  void add(double x) { accumulate(x, false); }
  void subtract(double x) { accumulate(x, true); }

  double value() const {
    if (nonFinite_ != 0) return std::numeric_limits<double>::quiet_NaN();
    std::array<std::uint64_t, kLimbs> a = limbs_;
    const bool negative = (a[kLimbs - 1] >> 63) != 0;
    if (negative) {  // two's complement: invert and add one
      std::uint64_t carry = 1;
      for (std::uint64_t& l : a) {
        l = ~l + carry;
        carry = carry && l == 0;
      }
    }
    int top = kLimbs - 1;
    while (top >= 0 && a[static_cast<std::size_t>(top)] == 0) --top;
    if (top < 0) return 0.0;
    double r;
    if (top == 0) {
      // Below 2^-1010: below 2^-1022 (a[0] < 2^52) the subnormal is exact, above it the one
      // rounding of the conversion stays the only one.
      r = std::ldexp(static_cast<double>(a[0]), -1074);
    } else {
      // The top 128 bits, with the bits below folded into a sticky bit 0: the leading bit is at
      // least bit 64, so bit 0 lies below the rounding position and the conversion rounds once.
      Wide v =
          (static_cast<Wide>(a[static_cast<std::size_t>(top)]) << 64) | a[static_cast<std::size_t>(top - 1)];
      for (int k = 0; k < top - 1; ++k)
        if (a[static_cast<std::size_t>(k)] != 0) {
          v |= 1;
          break;
        }
      r = std::ldexp(static_cast<double>(v), 64 * (top - 1) - 1074);
    }
    return negative ? -r : r;
  }

  bool operator==(const ExactSum& o) const { return limbs_ == o.limbs_ && nonFinite_ == o.nonFinite_; }

 private:
  static constexpr int kLimbs = 34;  // 2176 bits: 1074 + 1024 value bits, carry room, sign
  // GCC's and Clang's 128-bit integer: its conversion to double rounds once, correctly.
  __extension__ typedef unsigned __int128 Wide;

  void accumulate(double x, bool negate) {
    if (!std::isfinite(x)) {
      nonFinite_ += negate ? -1 : 1;
      return;
    }
    std::uint64_t bits;
    std::memcpy(&bits, &x, sizeof bits);
    const int biased = static_cast<int>((bits >> 52) & 0x7ff);
    std::uint64_t mantissa = bits & ((std::uint64_t{1} << 52) - 1);
    if (biased != 0) mantissa |= std::uint64_t{1} << 52;  // |x| = mantissa 2^(biased - 1075)
    if (mantissa == 0) return;
    const int shift = biased == 0 ? 0 : biased - 1;  // of mantissa's bit 0 above 2^-1074
    const std::size_t limb = static_cast<std::size_t>(shift / 64);
    const int offset = shift % 64;
    const std::uint64_t lo = mantissa << offset;
    const std::uint64_t hi = offset == 0 ? 0 : mantissa >> (64 - offset);
    // limb + 1 <= 32: the largest double's mantissa ends in limb 32, below the carry room.
    if (((bits >> 63) != 0) != negate) {
      std::uint64_t borrow = 0;
      subtractAt(limb, lo, borrow);
      subtractAt(limb + 1, hi, borrow);
      for (std::size_t k = limb + 2; borrow && k < kLimbs; ++k) borrow = limbs_[k]-- == 0;
    } else {
      std::uint64_t carry = 0;
      addAt(limb, lo, carry);
      addAt(limb + 1, hi, carry);
      for (std::size_t k = limb + 2; carry && k < kLimbs; ++k) carry = ++limbs_[k] == 0;
    }
  }
  void addAt(std::size_t k, std::uint64_t v, std::uint64_t& carry) {
    const std::uint64_t s = limbs_[k] + v;
    const std::uint64_t out = s + carry;
    carry = static_cast<std::uint64_t>(s < v) | static_cast<std::uint64_t>(out < s);
    limbs_[k] = out;
  }
  void subtractAt(std::size_t k, std::uint64_t v, std::uint64_t& borrow) {
    const std::uint64_t d = limbs_[k] - v;
    const std::uint64_t out = d - borrow;
    borrow = static_cast<std::uint64_t>(limbs_[k] < v) | static_cast<std::uint64_t>(d < borrow);
    limbs_[k] = out;
  }

  std::array<std::uint64_t, kLimbs> limbs_{};  // two's complement, bit 0 weighs 2^-1074
  long nonFinite_ = 0;                         // non-finite values held (added minus subtracted)
};

struct MassLedger {
  double initialMass = 0.0;   ///< kg, total at the start of the run
  double particleMass = 0.0;  ///< kg, mass currently held by DEM particles
  double leftDomain = 0.0;    ///< kg, mass that left the grid's extent

  /// Total soil mass given the grid's current mass (kg).
  double total(double gridMass) const { return gridMass + particleMass + leftDomain; }
  /// Relative drift of the total against the initial mass (dimensionless).
  double drift(double gridMass) const {
    return initialMass > 0.0 ? (total(gridMass) - initialMass) / initialMass : 0.0;
  }
};

}  // namespace soil
