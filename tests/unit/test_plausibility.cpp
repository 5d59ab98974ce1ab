// The axis's plausibility stage: range, rate of change scaled by lost samples, stuck sensor (no
// response to excitation), on raw bus units.
#include "imptrack/app/plausibility.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <utility>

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
const std::int32_t kPosLimit = raw(kCfg.limits.state[0], SensorMsg::kPosition.factor);
const std::int32_t kVelLimit = raw(kCfg.limits.state[1], SensorMsg::kVelocity.factor);
const std::int32_t kPresLimit = raw(kCfg.limits.state[2], SensorMsg::kPressure.factor);
const std::int32_t kStep = raw(kCfg.limits.max_position_step, SensorMsg::kPosition.factor);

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

// The stuck check: identical samples are a fault only under excitation, the valve command
// summed over a block of `stuck_block_cycles` identical samples differing from the previous
// block's sum by more than `limits.stuck_excitation` (raw command x cycles).
constexpr int kBlock = 25;
constexpr std::int32_t kExcitation = 80;

TEST(Plausibility, StuckThresholdFollowsFromThePlantAndTheLsbs) {
  static_assert(stuck_excitation_bound(1e-3, kBlock) == kExcitation);
  EXPECT_EQ(kCfg.stuck_block_cycles, kBlock);
  EXPECT_EQ(kCfg.limits.stuck_excitation, kExcitation);
  // The leakage term grows with the block's duration; the LSB terms shrink with the period.
  EXPECT_GT(stuck_excitation_bound(1e-3, 50), kExcitation);
  EXPECT_GT(stuck_excitation_bound(0.5e-3, kBlock), kExcitation);
}

// Feeds `n` copies of `s` with command(i) for the i-th; returns the index of the first
// implausible one, or -1.
template <typename F>
int first_implausible(Plausibility& p, const SensorMsg& s, int n, F command) {
  for (int i = 0; i < n; ++i) {
    if (!p.check(s, E2ECheck::kOk, 0, static_cast<std::int16_t>(command(i)))) return i;
  }
  return -1;
}

TEST(Plausibility, AStillAxisIsNotStuck) {
  // Identical samples for 60 s under a steady command: standstill at 0 V, holding against a
  // leakage at 3.6 V, the command flickering by one LSB (0.5 mV) in the controller's rounding.
  const SensorMsg still = sample(100, 0, 6300);
  for (const int u : {0, 7200, -20000}) {
    Plausibility p{kCfg};
    EXPECT_EQ(first_implausible(p, still, 60000, [u](int) { return u; }), -1) << u;
    EXPECT_EQ(p.stuck_run(), 60000 - 1);
    EXPECT_FALSE(p.stuck());
  }
  Plausibility q{kCfg};
  EXPECT_EQ(first_implausible(q, still, 60000, [](int i) { return 7200 + (i % 3 == 0); }), -1);
  // A slow drift of the command, 1 LSB per 10 ms: 62.5 raw x cycles between blocks, below 80.
  Plausibility r{kCfg};
  EXPECT_EQ(first_implausible(r, still, 2000, [](int i) { return i / 10; }), -1);
}

TEST(Plausibility, FrozenSensorUnderAChangingCommandIsStuckWithinTwoBlocks) {
  // Sample 0 starts the run, samples 1..25 are block 1, 26..50 block 2: a command changing from
  // the start is found at the end of block 2, sample 50 (51 identical samples).
  const SensorMsg frozen = sample(100, -3, 7);
  Plausibility ramp{kCfg};
  EXPECT_EQ(first_implausible(ramp, frozen, 200, [](int i) { return i; }), 2 * kBlock);
  EXPECT_EQ(ramp.stuck_run(), 2 * kBlock);
  // A step of 4 LSB (2 mV) between the blocks: 25 x 4 = 100 > 80.
  Plausibility step{kCfg};
  EXPECT_EQ(first_implausible(step, frozen, 200, [](int i) { return i > kBlock ? 4 : 0; }),
            2 * kBlock);
  // A step of 3 LSB (75 <= 80) is not enough.
  Plausibility small{kCfg};
  EXPECT_EQ(first_implausible(small, frozen, 200, [](int i) { return i > kBlock ? 3 : 0; }), -1);
  // A change that starts later is found at the end of the first block after the one it began
  // in: the step at sample 60 (block 3 = 51..75) is found at sample 75.
  Plausibility late{kCfg};
  EXPECT_EQ(first_implausible(late, frozen, 300, [](int i) { return i >= 60 ? 20 : 0; }),
            3 * kBlock);
}

TEST(Plausibility, StuckBoundaryIsAStrictExcessOverTheThreshold) {
  const SensorMsg frozen = sample(5, 0, 1);
  // One sample of block 2 carries the whole difference.
  for (const auto& [extra, stuck] :
       {std::pair{kExcitation, false}, std::pair{kExcitation + 1, true},
        std::pair{-kExcitation, false}, std::pair{-kExcitation - 1, true}}) {
    Plausibility p{kCfg};
    const int e = extra;
    const int got = first_implausible(p, frozen, 2 * kBlock + 1,
                                      [e](int i) { return 1000 + (i == 40 ? e : 0); });
    EXPECT_EQ(got, stuck ? 2 * kBlock : -1) << extra;
  }
  // Fewer than two blocks of identical samples: never a fault, whatever the command.
  Plausibility p{kCfg};
  EXPECT_EQ(first_implausible(p, frozen, 2 * kBlock, [](int i) { return i * 400; }), -1);
}

TEST(Plausibility, StuckStaysUntilTheSensorMovesThenTheRunStartsAgain) {
  const SensorMsg frozen = sample(100, -3, 7);
  Plausibility p{kCfg};
  ASSERT_EQ(first_implausible(p, frozen, 100, [](int i) { return 10 * i; }), 2 * kBlock);
  // Without excitation (safe state, 0 V) the frozen samples stay implausible.
  for (int i = 0; i < 500; ++i) ASSERT_FALSE(p.check(frozen, E2ECheck::kOk, 0, 0)) << i;
  EXPECT_TRUE(p.stuck());
  // One channel moving by one LSB is a live sensor.
  EXPECT_TRUE(p.check(sample(100, -3, 8), E2ECheck::kOk, 0, 0));
  EXPECT_EQ(p.stuck_run(), 0);
  EXPECT_FALSE(p.stuck());
  // A new run (from the sample above) needs its own two blocks.
  EXPECT_EQ(first_implausible(p, sample(100, -3, 8), 200, [](int i) { return 10 * i; }),
            2 * kBlock - 1);
  // Position and velocity frozen but pressure alive, under a large command ramp: not stuck.
  Plausibility q{kCfg};
  for (int i = 0; i < 500; ++i) {
    ASSERT_TRUE(
        q.check(sample(100, -3, i & 1), E2ECheck::kOk, 0, static_cast<std::int16_t>(10 * i)))
        << i;
  }
}

TEST(Plausibility, LostSamplesAndWrongSequenceRestartTheBlocks) {
  const SensorMsg s = sample(1, 2, 3);
  const auto ramp = [](int i) { return static_cast<std::int16_t>(10 * i); };
  Plausibility p{kCfg};
  for (int i = 0; i < 40; ++i) ASSERT_TRUE(p.check(s, E2ECheck::kOk, 0, ramp(i))) << i;
  // A gap: its periods' commands are unknown here, the blocks start again (the run goes on).
  ASSERT_TRUE(p.check(s, E2ECheck::kOkSomeLost, 2, ramp(40)));
  EXPECT_EQ(p.stuck_run(), 40);
  int i = 0;
  while (i < 200 && p.check(s, E2ECheck::kOk, 0, ramp(41 + i))) ++i;
  EXPECT_EQ(i, 2 * kBlock - 1);  // two full blocks after the gap
  // WRONG_SEQUENCE: no predecessor, the run itself restarts.
  Plausibility q{kCfg};
  for (int k = 0; k < 40; ++k) ASSERT_TRUE(q.check(s, E2ECheck::kOk, 0, ramp(k)));
  EXPECT_TRUE(q.check(s, E2ECheck::kWrongSequence, 9, ramp(40)));
  EXPECT_EQ(q.stuck_run(), 0);
  EXPECT_EQ(first_implausible(q, s, 200, ramp), 2 * kBlock - 1);
}

TEST(Plausibility, StuckCheckCanBeDisabled) {
  SupervisorConfig cfg;
  cfg.stuck_block_cycles = 0;
  Plausibility off{cfg};
  const SensorMsg s = sample(1, 2, 3);
  for (int i = 0; i < 1000; ++i) {
    ASSERT_TRUE(off.check(s, E2ECheck::kOk, 0, static_cast<std::int16_t>(10 * i))) << i;
  }
}

TEST(Plausibility, HydraulicDefaultsAreTheHydraulicLayoutsLimits) {
  // The default configuration is the hydraulic axis's, bit for bit as before the layouts.
  EXPECT_EQ(kCfg.sensor_layout, &kHydraulicSensor);
  EXPECT_EQ(kPosLimit, 1500000);  // 0.15 m / 1e-7 m
  EXPECT_EQ(kVelLimit, 3750);     // 0.75 m/s / 2e-4 m/s
  EXPECT_EQ(kPresLimit, 60000);   // 15 MPa / 250 Pa
  EXPECT_EQ(kStep, 10000);        // 1 mm / 1e-7 m
}

TEST(Plausibility, DcMotorLimitsInItsLayoutsUnits) {
  const SupervisorConfig cfg = supervisor_config(kDcMotorSensor, kDcMotorLimits, kAllSignals);
  Plausibility p{cfg};
  // 2 rad at 1 urad, 480 rad/s at 4 mrad/s, 6.5 A at 4 mA: within the layout's ranges.
  const std::int32_t pos = raw(2.0, 1e-6), vel = raw(480.0, 4e-3), cur = raw(6.5, 4e-3);
  EXPECT_EQ(pos, 2000000);
  EXPECT_EQ(vel, 120000);
  EXPECT_EQ(cur, 1625);
  for (const SensorSignal& s : kDcMotorSensor.x) EXPECT_TRUE(s.present);
  EXPECT_LT(pos, signed_max(kDcMotorSensor.x[0].signal.len));
  EXPECT_LT(vel, signed_max(kDcMotorSensor.x[1].signal.len));
  EXPECT_LT(cur, signed_max(kDcMotorSensor.x[2].signal.len));
  // 1.5 rad, 400 rad/s, 5 A: plausible for the motor (each far outside the hydraulic limits in
  // the motor's raw units); one LSB over a limit is not.
  EXPECT_TRUE(p.check(sample(1500000, 100000, 1250), E2ECheck::kWrongSequence, 0));
  EXPECT_FALSE(p.check(sample(pos + 1, 0, 0), E2ECheck::kWrongSequence, 0));
  EXPECT_FALSE(p.check(sample(0, vel + 1, 0), E2ECheck::kWrongSequence, 0));
  EXPECT_FALSE(p.check(sample(0, 0, -cur - 1), E2ECheck::kWrongSequence, 0));
  // Rate of change: 0.5 rad per cycle.
  EXPECT_TRUE(p.check(sample(0), E2ECheck::kWrongSequence, 0));
  EXPECT_TRUE(p.check(sample(500000), E2ECheck::kOk, 0));
  EXPECT_FALSE(p.check(sample(1000001), E2ECheck::kOk, 0));
  // The motor's stuck threshold (config.hpp): 2 x 5.26e-4 V s / 5e-7 V s, rounded up.
  EXPECT_EQ(kDcMotorLimits.stuck_excitation, 2105);
}

}  // namespace
}  // namespace imptrack::app
