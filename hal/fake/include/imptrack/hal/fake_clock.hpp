// FAKE CLOCK FOR UNIT TESTS ONLY (with the fake bus, imptrack::hal_fake; host builds only).
//
// A hal::Clock whose time moves only when the test (or the code under test, through
// sleep_until) moves it, so timeouts, watchdogs and timer schedules are deterministic:
//   * monotonic_ns() is the manual time; realtime_ns() is the same time plus a fixed offset
//     (set_realtime_offset_ns), the relation the kernel's receive timestamps have to
//     CLOCK_MONOTONIC on a host that does not step its wall clock;
//   * sleep_until(d) advances the time to d (never backwards) and counts the call, as if the
//     caller had slept exactly until its deadline.
// Single-threaded; not for the SIL or anything measuring time.
#pragma once

#include <cstdint>

#include "imptrack/hal/clock.hpp"

namespace imptrack::hal::fake {

class FakeClock {
 public:
  std::int64_t monotonic_ns() const noexcept { return now_ns_; }
  std::int64_t realtime_ns() const noexcept { return now_ns_ + realtime_offset_ns_; }
  Status sleep_until(std::int64_t deadline_ns) noexcept {
    ++sleeps_;
    if (deadline_ns > now_ns_) now_ns_ = deadline_ns;
    return Status::success();
  }

  void set_ns(std::int64_t t) noexcept { now_ns_ = t; }
  void advance_ns(std::int64_t dt) noexcept { now_ns_ += dt; }
  void set_realtime_offset_ns(std::int64_t off) noexcept { realtime_offset_ns_ = off; }
  std::int64_t realtime_offset_ns() const noexcept { return realtime_offset_ns_; }
  std::uint64_t sleeps() const noexcept { return sleeps_; }

 private:
  std::int64_t now_ns_ = 0;
  std::int64_t realtime_offset_ns_ = 0;
  std::uint64_t sleeps_ = 0;
};

static_assert(Clock<FakeClock>);

}  // namespace imptrack::hal::fake
