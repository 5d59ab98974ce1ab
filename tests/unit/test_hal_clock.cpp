// Monotonic clock and absolute-deadline periodic sleep.
#include <gtest/gtest.h>

#include <ctime>

#include "imptrack/hal/clock.hpp"

namespace hal = imptrack::hal;

TEST(HalClock, MonotonicIncreases) {
  const std::int64_t a = hal::monotonic_ns();
  const std::int64_t b = hal::monotonic_ns();
  EXPECT_GT(a, 0);
  EXPECT_GE(b, a);
  EXPECT_GT(hal::realtime_ns(), 1'600'000'000LL * hal::kNsPerSec);
}

TEST(HalClock, SleepUntilAbsoluteDeadline) {
  const std::int64_t t0 = hal::monotonic_ns();
  ASSERT_TRUE(hal::sleep_until(t0 + 5'000'000).ok());
  EXPECT_GE(hal::monotonic_ns(), t0 + 5'000'000);
  ASSERT_TRUE(hal::sleep_until(t0).ok());  // past: returns at once
  EXPECT_EQ(hal::sleep_until(-1).code, hal::Errc::kInvalidArgument);
}

TEST(HalClock, PeriodicTimerKeepsTheGrid) {
  hal::PeriodicTimer t;
  EXPECT_EQ(t.wait().code, hal::Errc::kNotOpen);
  EXPECT_EQ(t.start(0).code, hal::Errc::kInvalidArgument);
  const std::int64_t period = 2'000'000;
  const std::int64_t t0 = hal::monotonic_ns();
  ASSERT_TRUE(t.start(period, t0 + period).ok());
  for (int k = 1; k <= 20; ++k) {
    const std::int64_t due = t.next_deadline_ns();
    std::uint32_t missed = 99;
    ASSERT_TRUE(t.wait(&missed).ok());
    const std::int64_t now = hal::monotonic_ns();
    // A loaded machine may skip deadlines (counted); never wake before the one used.
    EXPECT_GE(now, due + static_cast<std::int64_t>(missed) * period) << "woke early, cycle " << k;
  }
  EXPECT_EQ(t.cycles(), 20u);
  EXPECT_EQ(t.next_deadline_ns(),
            t0 + static_cast<std::int64_t>(21 + t.overruns()) * period);  // still on the grid
}

TEST(HalClock, OverrunsAreSkippedAndCounted) {
  hal::PeriodicTimer t;
  const std::int64_t period = 1'000'000;
  const std::int64_t t0 = hal::monotonic_ns();
  ASSERT_TRUE(t.start(period, t0 + period).ok());
  ASSERT_TRUE(t.wait().ok());
  // A cycle of 5.5 periods: the deadlines passed meanwhile are skipped, not run in a burst.
  const timespec work{0, 5'500'000};
  nanosleep(&work, nullptr);
  std::uint32_t missed = 0;
  ASSERT_TRUE(t.wait(&missed).ok());
  EXPECT_GE(missed, 5u);
  EXPECT_EQ(t.overruns(), missed);
  const std::int64_t grid = (t.next_deadline_ns() - t0) % period;
  EXPECT_EQ(grid, 0);
}
