// The axis's plausibility stage: range, rate of change scaled by lost samples, stuck sensor, on
// raw bus units.
#include "imptrack/app/plausibility.hpp"

#include <gtest/gtest.h>

#include <cstdint>

#include "imptrack/protocol/messages.hpp"

namespace imptrack::app {
namespace {

using namespace protocol;

SensorMsg sample(std::int32_t pos, std::int32_t vel = 0, std::int32_t pres = 0) {
  SensorMsg s;
  s.position = pos;
  s.velocity = vel;
  s.pressure = pres;
  return s;
}

constexpr std::int32_t raw(double physical, double factor) {
  return Plausibility::raw_limit(physical, factor);
}

const SupervisorConfig kCfg{};
const std::int32_t kPosLimit = raw(kCfg.position_limit_m, SensorMsg::kPosition.factor);
const std::int32_t kVelLimit = raw(kCfg.velocity_limit_mps, SensorMsg::kVelocity.factor);
const std::int32_t kPresLimit = raw(kCfg.pressure_limit_pa, SensorMsg::kPressure.factor);
const std::int32_t kStep = raw(kCfg.max_position_step_m, SensorMsg::kPosition.factor);

TEST(Plausibility, LimitsAreConvertedToRawUnitsAndSaturate) {
  EXPECT_GT(kStep, 0);
  EXPECT_GT(kPosLimit, kStep);
  EXPECT_EQ(Plausibility::raw_limit(1e30, 1.0), 2147483647);
  EXPECT_EQ(Plausibility::raw_limit(10.0, 0.5), 20);
}

TEST(Plausibility, RangeOfEveryChannel) {
  // Every case starts fresh (a WRONG_SEQUENCE sample has no predecessor to compare with).
  const auto first = [](const SensorMsg& s) {
    Plausibility p{kCfg};
    return p.check(s, E2ECheck::kWrongSequence, 0);
  };
  EXPECT_TRUE(first(sample(kPosLimit, kVelLimit, kPresLimit)));
  EXPECT_TRUE(first(sample(-kPosLimit, -kVelLimit, -kPresLimit)));
  EXPECT_FALSE(first(sample(kPosLimit + 1)));
  EXPECT_FALSE(first(sample(-kPosLimit - 1)));
  EXPECT_FALSE(first(sample(0, kVelLimit + 1)));
  EXPECT_FALSE(first(sample(0, -kVelLimit - 1)));
  EXPECT_FALSE(first(sample(0, 0, kPresLimit + 1)));
  EXPECT_FALSE(first(sample(0, 0, -kPresLimit - 1)));
  // The most negative raw value has no int32 magnitude: still out of range, no overflow.
  EXPECT_FALSE(first(sample(INT32_MIN)));
  EXPECT_FALSE(first(sample(0, INT32_MIN)));
  EXPECT_FALSE(first(sample(0, 0, INT32_MIN)));
}

TEST(Plausibility, RateOfChangeAgainstThePreviousSample) {
  Plausibility p{kCfg};
  EXPECT_TRUE(p.check(sample(0, 0, 1), E2ECheck::kOk, 0));
  EXPECT_TRUE(p.check(sample(kStep, 0, 2), E2ECheck::kOk, 0));           // exactly the limit
  EXPECT_FALSE(p.check(sample(2 * kStep + 1, 0, 3), E2ECheck::kOk, 0));  // one LSB more
  EXPECT_TRUE(p.check(sample(kStep + 2, 0, 4), E2ECheck::kOk, 0));       // back down by kStep - 1
  EXPECT_TRUE(p.check(sample(2, 0, 5), E2ECheck::kOk, 0));               // down by exactly kStep
  EXPECT_FALSE(p.check(sample(-kStep + 1, 0, 6), E2ECheck::kOk, 0));     // down by kStep + 1
}

TEST(Plausibility, RateLimitScalesWithLostSamples) {
  Plausibility p{kCfg};
  ASSERT_TRUE(p.check(sample(0, 0, 1), E2ECheck::kOk, 0));
  EXPECT_TRUE(p.check(sample(2 * kStep, 0, 2), E2ECheck::kOkSomeLost, 1));  // two periods
  EXPECT_FALSE(p.check(sample(2 * kStep + 2 * kStep + 1, 0, 3), E2ECheck::kOkSomeLost, 1));
  // The lost count is ignored unless the result is OK_SOME_LOST.
  Plausibility q{kCfg};
  ASSERT_TRUE(q.check(sample(0, 0, 1), E2ECheck::kOk, 0));
  EXPECT_FALSE(q.check(sample(2 * kStep, 0, 2), E2ECheck::kOk, 1));
}

TEST(Plausibility, AfterWrongSequenceOnlyTheRangeApplies) {
  Plausibility p{kCfg};
  ASSERT_TRUE(p.check(sample(0, 0, 1), E2ECheck::kOk, 0));
  EXPECT_TRUE(p.check(sample(50 * kStep, 0, 2), E2ECheck::kWrongSequence, 14));
  EXPECT_TRUE(p.check(sample(51 * kStep, 0, 3), E2ECheck::kOk, 0));  // compared with 50 kStep
}

TEST(Plausibility, AnImplausibleSampleIsThePreviousOfTheNextCheck) {
  Plausibility p{kCfg};
  ASSERT_TRUE(p.check(sample(0, 0, 1), E2ECheck::kOk, 0));
  EXPECT_FALSE(p.check(sample(10 * kStep, 0, 2), E2ECheck::kOk, 0));     // a jump
  EXPECT_TRUE(p.check(sample(10 * kStep + 1, 0, 3), E2ECheck::kOk, 0));  // settled there
}

TEST(Plausibility, StuckSensorAfterStuckCyclesRepeatsUntilItMoves) {
  SupervisorConfig cfg;
  cfg.stuck_cycles = 5;
  Plausibility p{cfg};
  const SensorMsg frozen = sample(100, -3, 7);
  EXPECT_TRUE(p.check(frozen, E2ECheck::kOk, 0));  // the first of the run
  for (int repeat = 1; repeat < 5; ++repeat) {
    EXPECT_TRUE(p.check(frozen, E2ECheck::kOk, 0)) << repeat;
    EXPECT_EQ(p.stuck_run(), repeat);
  }
  for (int more = 0; more < 20; ++more) EXPECT_FALSE(p.check(frozen, E2ECheck::kOk, 0)) << more;
  // One channel moving by one LSB is a live sensor.
  EXPECT_TRUE(p.check(sample(100, -3, 8), E2ECheck::kOk, 0));
  EXPECT_EQ(p.stuck_run(), 0);
  // Position and velocity frozen but pressure alive: not stuck.
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(p.check(sample(100, -3, i & 1), E2ECheck::kOk, 0));
}

TEST(Plausibility, StuckCountRestartsAfterWrongSequenceAndCanBeDisabled) {
  SupervisorConfig cfg;
  cfg.stuck_cycles = 3;
  Plausibility p{cfg};
  const SensorMsg s = sample(1, 2, 3);
  EXPECT_TRUE(p.check(s, E2ECheck::kOk, 0));
  EXPECT_TRUE(p.check(s, E2ECheck::kOk, 0));
  EXPECT_TRUE(p.check(s, E2ECheck::kOk, 0));
  EXPECT_TRUE(p.check(s, E2ECheck::kWrongSequence, 9));  // no predecessor: the run restarts
  EXPECT_EQ(p.stuck_run(), 0);
  cfg.stuck_cycles = 0;
  Plausibility off{cfg};
  for (int i = 0; i < 1000; ++i) ASSERT_TRUE(off.check(s, E2ECheck::kOk, 0)) << i;
}

}  // namespace
}  // namespace imptrack::app
