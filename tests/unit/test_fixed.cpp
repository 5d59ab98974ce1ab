#include "imptrack/fixed.hpp"

#include <cstdint>
#include <limits>

#include <gtest/gtest.h>

namespace imptrack {
namespace {

constexpr std::int32_t kMax = std::numeric_limits<std::int32_t>::max();
constexpr std::int32_t kMin = std::numeric_limits<std::int32_t>::min();

using Q16 = Fixed<16>;
using Q31 = Fixed<31>;

TEST(FixedFromDouble, RoundsToNearestWithTiesAwayFromZero) {
  // Q1: LSB = 0.5, so 0.25 and 0.75 are exact ties between representable values.
  EXPECT_EQ(Fixed<1>::from_double(0.25).raw(), 1);
  EXPECT_EQ(Fixed<1>::from_double(0.75).raw(), 2);
  EXPECT_EQ(Fixed<1>::from_double(-0.25).raw(), -1);
  EXPECT_EQ(Fixed<1>::from_double(-0.75).raw(), -2);
  EXPECT_EQ(Fixed<1>::from_double(0.2499).raw(), 0);
  EXPECT_EQ(Fixed<1>::from_double(-0.2499).raw(), 0);
  EXPECT_EQ(Q16::from_double(1.0).raw(), 65536);
  EXPECT_DOUBLE_EQ(Q16::from_double(-3.25).to_double(), -3.25);
}

TEST(FixedFromDouble, SaturatesOutOfRangeAndMapsNanToZero) {
  EXPECT_EQ(Q16::from_double(1e9).raw(), kMax);
  EXPECT_EQ(Q16::from_double(-1e9).raw(), kMin);
  EXPECT_EQ(Q16::from_double(std::numeric_limits<double>::infinity()).raw(), kMax);
  EXPECT_EQ(Q16::from_double(-std::numeric_limits<double>::infinity()).raw(), kMin);
  EXPECT_EQ(Q16::from_double(std::numeric_limits<double>::quiet_NaN()).raw(), 0);
  // -1.0 is exactly INT32_MIN in Q31; +1.0 is one LSB out of range.
  EXPECT_EQ(Q31::from_double(-1.0).raw(), kMin);
  EXPECT_EQ(Q31::from_double(1.0).raw(), kMax);
}

TEST(FixedArithmetic, AddAndSubtractSaturateAtBothEnds) {
  EXPECT_EQ((Q16::max() + Q16::lsb()).raw(), kMax);
  EXPECT_EQ((Q16::min() - Q16::lsb()).raw(), kMin);
  EXPECT_EQ((Q16::min() + Q16::min()).raw(), kMin);
  EXPECT_EQ((Q16::max() - Q16::min()).raw(), kMax);
  EXPECT_EQ((Q16::from_raw(5) - Q16::from_raw(7)).raw(), -2);
}

TEST(FixedArithmetic, NegatingIntMinSaturates) {
  EXPECT_EQ((-Q16::min()).raw(), kMax);
  EXPECT_EQ((-Q16::max()).raw(), -kMax);
  EXPECT_EQ((-Q16::from_raw(0)).raw(), 0);
}

TEST(FixedArithmetic, MultiplyRoundsTiesAwayFromZero) {
  // 3 LSB * 0.5 = 1.5 LSB -> 2; -3 LSB * 0.5 -> -2; 1 LSB * 0.5 = 0.5 LSB -> 1.
  const Q16 half = Q16::from_double(0.5);
  EXPECT_EQ((Q16::from_raw(3) * half).raw(), 2);
  EXPECT_EQ((Q16::from_raw(-3) * half).raw(), -2);
  EXPECT_EQ((Q16::from_raw(1) * half).raw(), 1);
  EXPECT_EQ((Q16::from_raw(-1) * half).raw(), -1);
  // Just below a tie rounds down: 1 LSB * (0.5 - 1 LSB).
  EXPECT_EQ((Q16::from_raw(1) * Q16::from_raw(32767)).raw(), 0);
  EXPECT_DOUBLE_EQ((Q16::from_double(1.5) * Q16::from_double(-2.0)).to_double(), -3.0);
}

TEST(FixedArithmetic, MultiplySaturatesIncludingIntMinSquared) {
  EXPECT_EQ((Q16::max() * Q16::max()).raw(), kMax);
  EXPECT_EQ((Q16::min() * Q16::max()).raw(), kMin);
  // INT32_MIN * INT32_MIN in Q31 is exactly +1.0, one LSB above the largest value.
  EXPECT_EQ((Q31::min() * Q31::min()).raw(), kMax);
  EXPECT_EQ((Q31::min() * Q31::from_double(0.5)).raw(), kMin / 2);
}

TEST(FixedMixedFormat, MultiplyIntoAThirdFormat) {
  const Fixed<30> c = Fixed<30>::from_double(0.999);
  const Fixed<20> v = Fixed<20>::from_double(-12.5);
  const auto p = mul<24>(c, v);
  static_assert(std::is_same_v<decltype(p), const Fixed<24>>);
  EXPECT_NEAR(p.to_double(), 0.999 * -12.5, Fixed<24>::resolution());
  // Scaling up (Out > A + B) is exact where it fits and saturates where it does not.
  EXPECT_EQ(mul<8>(Fixed<2>::from_raw(3), Fixed<2>::from_raw(5)).raw(), 15 * 16);
  EXPECT_EQ(mul<31>(Fixed<0>::from_raw(kMax), Fixed<0>::from_raw(2)).raw(), kMax);
  EXPECT_EQ(mul<31>(Fixed<0>::from_raw(kMin), Fixed<0>::from_raw(kMin)).raw(), kMax);
}

TEST(FixedMixedFormat, ProductMatchesExactRoundingOverManyValues) {
  // Exhaustive check against the exact rational result on a grid that includes ties.
  for (std::int32_t a = -300; a <= 300; a += 7) {
    for (std::int32_t b = -300; b <= 300; b += 11) {
      const auto p = mul<3>(Fixed<4>::from_raw(a), Fixed<2>::from_raw(b));
      // exact product in Q6, result in Q3: divide by 8, round half away from zero
      const std::int64_t exact = std::int64_t{a} * b;
      const std::int64_t mag = (exact < 0 ? -exact : exact);
      const std::int64_t q = (mag + 4) / 8;
      EXPECT_EQ(p.raw(), exact < 0 ? -q : q) << a << " * " << b;
    }
  }
}

TEST(FixedDivision, RoundsAndSaturates) {
  EXPECT_DOUBLE_EQ((Q16::from_double(1.0) / Q16::from_double(4.0)).to_double(), 0.25);
  EXPECT_EQ((Q16::from_raw(1) / Q16::from_double(2.0)).raw(), 1);    // 0.5 LSB -> 1
  EXPECT_EQ((Q16::from_raw(-1) / Q16::from_double(2.0)).raw(), -1);  // -0.5 LSB -> -1
  EXPECT_EQ((Q16::from_double(1.0) / Q16::from_raw(0)).raw(), kMax);
  EXPECT_EQ((Q16::from_double(-1.0) / Q16::from_raw(0)).raw(), kMin);
  EXPECT_EQ((Q16::from_raw(0) / Q16::from_raw(0)).raw(), 0);
  EXPECT_EQ((Q16::min() / Q16::from_double(-1.0)).raw(), kMax);
  EXPECT_EQ((Q16::max() / Q16::lsb()).raw(), kMax);
}

TEST(FixedConversion, RoundTripIsExactForRepresentableValues) {
  for (std::int32_t raw : {kMin, kMin + 1, -1, 0, 1, kMax - 1, kMax}) {
    EXPECT_EQ(Q16::from_double(Q16::from_raw(raw).to_double()).raw(), raw);
    EXPECT_EQ(Q31::from_double(Q31::from_raw(raw).to_double()).raw(), raw);
  }
}

TEST(FixedConstexpr, WorksInConstantExpressions) {
  constexpr Q16 a = Q16::from_double(2.5);
  constexpr Q16 b = a * a - Q16::from_double(0.25);
  static_assert(b.raw() == 6 * 65536);
  static_assert((-Q16::min()).raw() == kMax);
  SUCCEED();
}

}  // namespace
}  // namespace imptrack
