// Q-format fixed-point scalar on int32 storage.
//
// Fixed<F> holds the value raw * 2^-F in an int32. Products and sums go through int64 and are
// rounded to nearest (ties away from zero, so rounding is symmetric and unbiased for signed data)
// and saturated to [INT32_MIN, INT32_MAX] on overflow. No operation invokes undefined behaviour:
// negative values are never left-shifted (scaling uses multiplication), every narrowing is range
// checked, and negating INT32_MIN saturates to INT32_MAX.
//
// Freestanding: only <cstdint> and <limits>; constexpr throughout; no exceptions.
#pragma once

#include <cstdint>
#include <limits>

namespace imptrack {

namespace fixed_detail {

inline constexpr std::int64_t kInt32Max = std::numeric_limits<std::int32_t>::max();
inline constexpr std::int64_t kInt32Min = std::numeric_limits<std::int32_t>::min();

constexpr std::int32_t saturate32(std::int64_t v) noexcept {
  if (v > kInt32Max) return std::numeric_limits<std::int32_t>::max();
  if (v < kInt32Min) return std::numeric_limits<std::int32_t>::min();
  return static_cast<std::int32_t>(v);
}

// Round-to-nearest division by 2^shift, ties away from zero. Requires |v| < 2^63 - 2^62 so that
// the negation and the added half cannot overflow; every caller passes a value bounded by
// 2^62 (a product of two int32) or a saturated accumulator (see saturating_add64 below).
constexpr std::int64_t round_shift(std::int64_t v, int shift) noexcept {
  if (shift <= 0) return v;
  const std::int64_t half = std::int64_t{1} << (shift - 1);
  if (v >= 0) return (v + half) >> shift;
  return -((-v + half) >> shift);
}

// Accumulators saturate at +-2^62 so that round_shift's preconditions always hold and no int64
// operation can overflow.
inline constexpr std::int64_t kAccLimit = std::int64_t{1} << 62;

constexpr std::int64_t clamp_acc(std::int64_t v) noexcept {
  if (v > kAccLimit) return kAccLimit;
  if (v < -kAccLimit) return -kAccLimit;
  return v;
}

// Both operands are already within +-2^62, so their sum fits in int64 before clamping.
constexpr std::int64_t saturating_add64(std::int64_t a, std::int64_t b) noexcept {
  return clamp_acc(clamp_acc(a) + clamp_acc(b));
}

constexpr double pow2(int e) noexcept {
  double r = 1.0;
  for (int i = 0; i < e; ++i) r *= 2.0;
  for (int i = 0; i > e; --i) r *= 0.5;
  return r;
}

}  // namespace fixed_detail

template <int Frac>
class Fixed {
  static_assert(Frac >= 0 && Frac <= 31, "Fixed<F>: fractional bits must be in [0, 31]");

 public:
  using raw_type = std::int32_t;
  static constexpr int frac_bits = Frac;

  constexpr Fixed() noexcept = default;

  [[nodiscard]] static constexpr Fixed from_raw(std::int32_t raw) noexcept {
    Fixed f;
    f.raw_ = raw;
    return f;
  }

  // Round to nearest (ties away from zero), saturating; NaN maps to zero. Host code and
  // constant initialisation use this; the control step never converts from double.
  [[nodiscard]] static constexpr Fixed from_double(double v) noexcept {
    if (v != v) return Fixed{};  // NaN
    const double scaled = v * fixed_detail::pow2(Frac);
    if (scaled >= 2147483647.0) return max();
    if (scaled <= -2147483648.0) return min();
    auto t = static_cast<std::int64_t>(scaled);  // truncates toward zero, in range here
    const double rest = scaled - static_cast<double>(t);
    if (rest >= 0.5) ++t;
    if (rest <= -0.5) --t;
    return from_raw(fixed_detail::saturate32(t));
  }

  [[nodiscard]] constexpr double to_double() const noexcept {
    return static_cast<double>(raw_) / fixed_detail::pow2(Frac);
  }

  [[nodiscard]] constexpr std::int32_t raw() const noexcept { return raw_; }

  [[nodiscard]] static constexpr Fixed max() noexcept {
    return from_raw(std::numeric_limits<std::int32_t>::max());
  }
  [[nodiscard]] static constexpr Fixed min() noexcept {
    return from_raw(std::numeric_limits<std::int32_t>::min());
  }
  // One LSB: 2^-F.
  [[nodiscard]] static constexpr Fixed lsb() noexcept { return from_raw(1); }
  [[nodiscard]] static constexpr double resolution() noexcept {
    return 1.0 / fixed_detail::pow2(Frac);
  }

  friend constexpr Fixed operator+(Fixed a, Fixed b) noexcept {
    return from_raw(fixed_detail::saturate32(std::int64_t{a.raw_} + b.raw_));
  }
  friend constexpr Fixed operator-(Fixed a, Fixed b) noexcept {
    return from_raw(fixed_detail::saturate32(std::int64_t{a.raw_} - b.raw_));
  }
  friend constexpr Fixed operator-(Fixed a) noexcept {
    return from_raw(fixed_detail::saturate32(-std::int64_t{a.raw_}));
  }
  // Same-format product, rounded and saturated.
  friend constexpr Fixed operator*(Fixed a, Fixed b) noexcept {
    const std::int64_t p = std::int64_t{a.raw_} * std::int64_t{b.raw_};
    return from_raw(fixed_detail::saturate32(fixed_detail::round_shift(p, Frac)));
  }
  constexpr Fixed& operator+=(Fixed o) noexcept { return *this = *this + o; }
  constexpr Fixed& operator-=(Fixed o) noexcept { return *this = *this - o; }

  friend constexpr bool operator==(Fixed a, Fixed b) noexcept { return a.raw_ == b.raw_; }
  friend constexpr bool operator!=(Fixed a, Fixed b) noexcept { return a.raw_ != b.raw_; }
  friend constexpr bool operator<(Fixed a, Fixed b) noexcept { return a.raw_ < b.raw_; }
  friend constexpr bool operator>(Fixed a, Fixed b) noexcept { return a.raw_ > b.raw_; }
  friend constexpr bool operator<=(Fixed a, Fixed b) noexcept { return a.raw_ <= b.raw_; }
  friend constexpr bool operator>=(Fixed a, Fixed b) noexcept { return a.raw_ >= b.raw_; }

 private:
  std::int32_t raw_ = 0;
};

// Mixed-format product: Fixed<A> * Fixed<B> -> Fixed<Out>, one rounding, saturated. The exact
// product has A + B fractional bits; it is shifted right (rounded) or scaled up (saturated) to Out.
template <int Out, int A, int B>
[[nodiscard]] constexpr Fixed<Out> mul(Fixed<A> a, Fixed<B> b) noexcept {
  const std::int64_t p = std::int64_t{a.raw()} * std::int64_t{b.raw()};
  constexpr int shift = A + B - Out;
  if constexpr (shift >= 0) {
    return Fixed<Out>::from_raw(fixed_detail::saturate32(fixed_detail::round_shift(p, shift)));
  } else {
    // Scaling up: |p| <= 2^62 and the result saturates to int32 anyway, so clamp first.
    constexpr std::int64_t factor = std::int64_t{1} << (-shift);
    const std::int64_t bound = fixed_detail::kInt32Max + 1;
    if (p >= bound) return Fixed<Out>::max();
    if (p <= -bound) return Fixed<Out>::min();
    return Fixed<Out>::from_raw(fixed_detail::saturate32(p * factor));
  }
}

// Mixed-format quotient: Fixed<A> / Fixed<B> -> Fixed<Out>, rounded to nearest (ties away from
// zero) and saturated. Division by zero saturates toward the sign of the dividend; 0 / 0 is 0.
// Requires 0 <= Out - A + B <= 31 so that the scaled dividend stays within 2^62.
template <int Out, int A, int B>
[[nodiscard]] constexpr Fixed<Out> div(Fixed<A> a, Fixed<B> b) noexcept {
  constexpr int shift = Out - A + B;
  static_assert(shift >= 0 && shift <= 31, "div: unsupported format combination");
  if (b.raw() == 0) {
    if (a.raw() > 0) return Fixed<Out>::max();
    if (a.raw() < 0) return Fixed<Out>::min();
    return Fixed<Out>{};
  }
  std::int64_t num = std::int64_t{a.raw()} * (std::int64_t{1} << shift);
  std::int64_t den = b.raw();
  const bool negative = (num < 0) != (den < 0);
  if (num < 0) num = -num;
  if (den < 0) den = -den;
  std::int64_t q = (num + den / 2) / den;
  if (negative) q = -q;
  return Fixed<Out>::from_raw(fixed_detail::saturate32(q));
}

// Same-format division (see div). Not for the control step: used at enable time only.
template <int Frac>
constexpr Fixed<Frac> operator/(Fixed<Frac> a, Fixed<Frac> b) noexcept {
  return div<Frac>(a, b);
}

template <typename T>
inline constexpr bool is_fixed_v = false;
template <int F>
inline constexpr bool is_fixed_v<Fixed<F>> = true;

}  // namespace imptrack
