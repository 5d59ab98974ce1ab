// wide_mul (imptrack/wide_mul.hpp): the 16x16 partial-product form used on ARMv6-M must equal
// the int64 product for every input, and the bus-unit conversions built on it (IntMultiplier,
// RawToValue / ValueToRaw for Fixed<Q>) must give exactly what the former int64-mantissa,
// int64-product implementation gave. The host runs the partial products explicitly here, so the
// Cortex-M0+ arithmetic is checked on every host build (and bit for bit in QEMU by the PIL).
#include "imptrack/wide_mul.hpp"

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "imptrack/fixed.hpp"
#include "imptrack/signal_gain.hpp"

namespace imptrack {
namespace {

constexpr std::int32_t kMax = std::numeric_limits<std::int32_t>::max();
constexpr std::int32_t kMin = std::numeric_limits<std::int32_t>::min();

constexpr std::int64_t ref_mul(std::int32_t a, std::int32_t b) {
  return std::int64_t{a} * std::int64_t{b};
}

// Constant-evaluated: the form is usable at compile time and exact at the corners.
static_assert(wide_mul_detail::mul_partial(kMin, kMin) == ref_mul(kMin, kMin));
static_assert(wide_mul_detail::mul_partial(kMin, kMax) == ref_mul(kMin, kMax));
static_assert(wide_mul_detail::mul_partial(kMax, kMax) == ref_mul(kMax, kMax));
static_assert(wide_mul_detail::mul_partial(-1, kMin) == ref_mul(-1, kMin));
static_assert(wide_mul(kMin, -1) == ref_mul(kMin, -1));

// The former IntMultiplier (int64 mantissa, int64 product), kept verbatim as the reference.
class ReferenceMultiplier {
 public:
  constexpr explicit ReferenceMultiplier(double c) noexcept {
    const double mag = c < 0 ? -c : c;
    double scaled = mag;
    shift_ = 0;
    if (scaled > 0.0) {
      while (scaled < 536870912.0 && shift_ < 62) {
        scaled *= 2.0;
        ++shift_;
      }
      while (scaled >= 1073741824.0 && shift_ > 0) {
        scaled *= 0.5;
        --shift_;
      }
    }
    if (scaled >= 2147483647.0) scaled = 2147483647.0;
    const auto m = static_cast<std::int64_t>(scaled + 0.5);
    mantissa_ = c < 0 ? -m : m;
  }
  [[nodiscard]] constexpr std::int32_t operator()(std::int32_t x) const noexcept {
    return fixed_detail::saturate32(fixed_detail::round_shift(std::int64_t{x} * mantissa_, shift_));
  }

 private:
  std::int64_t mantissa_ = 0;
  int shift_ = 0;
};

const std::int32_t kEdges[] = {kMin,   kMin + 1, -65537, -65536, -65535, -32769,   -32768,
                               -32767, -2,       -1,     0,      1,      2,        32767,
                               32768,  32769,    65535,  65536,  65537,  kMax - 1, kMax};

TEST(WideMul, PartialProductsExactOnEdgeCases) {
  for (std::int32_t a : kEdges) {
    for (std::int32_t b : kEdges) {
      ASSERT_EQ(wide_mul_detail::mul_partial(a, b), ref_mul(a, b)) << a << " * " << b;
      ASSERT_EQ(wide_mul(a, b), ref_mul(a, b)) << a << " * " << b;
    }
  }
}

TEST(WideMul, PartialProductsExactOnRandomPairs) {
  std::mt19937 rng(20261214u);
  std::uniform_int_distribution<std::int32_t> full(kMin, kMax);
  std::uniform_int_distribution<std::int32_t> small(-70000, 70000);  // around the 2^16 split
  for (int i = 0; i < 1000000; ++i) {
    const std::int32_t a = full(rng);
    const std::int32_t b = (i % 4 == 0) ? small(rng) : full(rng);
    ASSERT_EQ(wide_mul_detail::mul_partial(a, b), ref_mul(a, b)) << a << " * " << b;
    ASSERT_EQ(wide_mul_detail::mul_partial(b, a), ref_mul(a, b)) << b << " * " << a;
  }
}

TEST(WideMul, IntMultiplierOutputsUnchanged) {
  // Constants over the whole range the constructor handles (shift 0 .. 62, both signs, the
  // clamp at 2^31 - 1 for c >= 2^30) against inputs at the edges and at random.
  std::mt19937 rng(4242u);
  std::uniform_real_distribution<double> exponent(-32.0, 31.5);
  std::uniform_int_distribution<std::int32_t> full(kMin, kMax);
  std::vector<double> constants = {0.0,          1.0,          -1.0,  0.5,    1.5e-7,  -3.0e4,
                                   1073741823.0, 1073741824.0, 4.0e9, -4.0e9, 1.0e-18, 0.999999999};
  for (int i = 0; i < 400; ++i) {
    const double c = std::exp2(exponent(rng));
    constants.push_back(i % 2 == 0 ? c : -c);
  }
  long checked = 0;
  for (double c : constants) {
    const IntMultiplier m(c);
    const ReferenceMultiplier r(c);
    for (std::int32_t x : kEdges) {
      ASSERT_EQ(m(x), r(x)) << "c=" << c << " x=" << x;
      ++checked;
    }
    for (int i = 0; i < 2500; ++i) {
      const std::int32_t x = full(rng);
      ASSERT_EQ(m(x), r(x)) << "c=" << c << " x=" << x;
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000000);
}

TEST(WideMul, BusConversionsForFixedUnchanged) {
  // RawToValue / ValueToRaw for the controller's value format: the gains the application
  // builds are k * 2^Q and k / 2^Q; compare with the reference multiplier on the same gains.
  constexpr int kQ = 23;
  const double gains[] = {1e-6, 1e-4, 1.0 / 3.0, 25.0, 1e-3 / 0.05, 0.001 * 4096.0, 1e4 / 7.0};
  std::mt19937 rng(7u);
  std::uniform_int_distribution<std::int32_t> full(kMin, kMax);
  for (double k : gains) {
    const RawToValue<Fixed<kQ>> to_value(k);
    const ValueToRaw<Fixed<kQ>> to_raw(k);
    const ReferenceMultiplier ref_to_value(k * fixed_detail::pow2(kQ));
    const ReferenceMultiplier ref_to_raw(k / fixed_detail::pow2(kQ));
    for (int i = 0; i < 20000; ++i) {
      const std::int32_t x = i < 21 ? kEdges[i] : full(rng);
      ASSERT_EQ(to_value(x).raw(), ref_to_value(x)) << "k=" << k << " raw=" << x;
      ASSERT_EQ(to_raw(Fixed<kQ>::from_raw(x)), ref_to_raw(x)) << "k=" << k << " value=" << x;
    }
  }
}

}  // namespace
}  // namespace imptrack
