// Constant gains between integer bus units and controller values.
//
// The bus carries integers (imptrack/protocol/messages.hpp); the controller runs in its own
// units and scalar type (imptrack/scaling.hpp). A sensor raw value becomes a controller value as
// value = raw * factor / scale (RawToValue); a command goes back as raw = value * scale / factor
// (ValueToRaw). For float and double each is one multiply. For Fixed<Q> each is an integer
// multiply by a constant mantissa followed by one rounded shift (IntMultiplier): no floating
// point at run time on an FPU-less target. Constructors are constexpr: build them at compile
// time or once at start-up.
#pragma once

#include <cstdint>

#include "imptrack/fixed.hpp"

namespace imptrack {

// x * c for integer x, c a constant: c ~= mantissa * 2^-shift with |mantissa| in [2^29, 2^30)
// (about 9 significant decimal digits), rounded to nearest, saturated to int32.
class IntMultiplier {
 public:
  constexpr IntMultiplier() noexcept = default;
  constexpr explicit IntMultiplier(double c) noexcept {
    const double mag = c < 0 ? -c : c;
    double scaled = mag;
    shift_ = 0;
    if (scaled > 0.0) {
      while (scaled < 536870912.0 && shift_ < 62) {  // 2^29
        scaled *= 2.0;
        ++shift_;
      }
      while (scaled >= 1073741824.0 && shift_ > 0) {  // 2^30
        scaled *= 0.5;
        --shift_;
      }
    }
    // c >= 2^30 would need a negative shift; products saturate at int32 anyway.
    if (scaled >= 2147483647.0) scaled = 2147483647.0;
    const auto m = static_cast<std::int64_t>(scaled + 0.5);
    mantissa_ = c < 0 ? -m : m;
  }
  [[nodiscard]] constexpr std::int32_t operator()(std::int32_t x) const noexcept {
    // |x| < 2^31 and |mantissa| < 2^31: the product fits in int64 (< 2^62).
    return fixed_detail::saturate32(fixed_detail::round_shift(std::int64_t{x} * mantissa_, shift_));
  }

 private:
  std::int64_t mantissa_ = 0;
  int shift_ = 0;
};

// value = raw * k
template <typename V>
class RawToValue {
 public:
  constexpr RawToValue() noexcept = default;
  constexpr explicit RawToValue(double k) noexcept : k_(static_cast<V>(k)) {}
  [[nodiscard]] constexpr V operator()(std::int32_t raw) const noexcept {
    return static_cast<V>(raw) * k_;
  }

 private:
  V k_{};
};

template <int Q>
class RawToValue<Fixed<Q>> {
 public:
  constexpr RawToValue() noexcept = default;
  constexpr explicit RawToValue(double k) noexcept : m_(k * fixed_detail::pow2(Q)) {}
  [[nodiscard]] constexpr Fixed<Q> operator()(std::int32_t raw) const noexcept {
    return Fixed<Q>::from_raw(m_(raw));
  }

 private:
  IntMultiplier m_;
};

// raw = round(value * k), saturated to int32
template <typename V>
class ValueToRaw {
 public:
  constexpr ValueToRaw() noexcept = default;
  constexpr explicit ValueToRaw(double k) noexcept : k_(static_cast<V>(k)) {}
  [[nodiscard]] constexpr std::int32_t operator()(V value) const noexcept {
    const V r = value * k_;
    if (!(r == r)) return 0;
    if (r >= static_cast<V>(2147483520.0)) return 2147483647;
    if (r <= static_cast<V>(-2147483520.0)) return -2147483647 - 1;
    return static_cast<std::int32_t>(r >= V{} ? r + static_cast<V>(0.5) : r - static_cast<V>(0.5));
  }

 private:
  V k_{};
};

template <int Q>
class ValueToRaw<Fixed<Q>> {
 public:
  constexpr ValueToRaw() noexcept = default;
  constexpr explicit ValueToRaw(double k) noexcept : m_(k / fixed_detail::pow2(Q)) {}
  [[nodiscard]] constexpr std::int32_t operator()(Fixed<Q> value) const noexcept {
    return m_(value.raw());
  }

 private:
  IntMultiplier m_;
};

}  // namespace imptrack
