// Time for the real-time mode: a monotonic clock and an absolute-deadline periodic sleep
// (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)), so the period does not drift with the time
// a cycle takes. Implemented in hal/posix/clock.cpp (library imptrack::hal_posix, Linux/POSIX).
//
// The Clock concept below is what the firmware's run-time (imptrack/app/node.hpp) needs from a
// time base; SystemClock is the POSIX one, a board port supplies its timer's, the unit tests a
// manual one (hal/fake/include/imptrack/hal/fake_clock.hpp).
#pragma once

#include <concepts>
#include <cstdint>

#include "imptrack/hal/can.hpp"  // Status, Errc

namespace imptrack::hal {

inline constexpr std::int64_t kNsPerSec = 1'000'000'000;

// CLOCK_MONOTONIC in nanoseconds (never jumps; the clock of every deadline in the HAL).
std::int64_t monotonic_ns() noexcept;
// CLOCK_REALTIME in nanoseconds (the clock of kernel CAN receive timestamps and candump).
std::int64_t realtime_ns() noexcept;

// Sleeps until CLOCK_MONOTONIC reaches deadline_ns (absolute). Restarts after signals.
// Returns at once if the deadline has passed.
Status sleep_until(std::int64_t deadline_ns) noexcept;

// A periodic activation on absolute CLOCK_MONOTONIC deadlines: deadline_k = start + k * period.
// wait() sleeps until the next deadline. If the caller reaches wait() after that deadline (the
// cycle overran), every deadline already passed is skipped and counted in overruns(), and the
// timer wakes at the next deadline in the future: the schedule stays on the original time grid
// (no drift, no burst of catch-up cycles).
class PeriodicTimer {
 public:
  // first_deadline_ns == 0: the first deadline is one period from now.
  Status start(std::int64_t period_ns, std::int64_t first_deadline_ns = 0) noexcept;
  // Sleeps until the next deadline. *missed (optional) receives the number of deadlines skipped
  // because the caller was late (0 in the normal case).
  Status wait(std::uint32_t* missed = nullptr) noexcept;

  std::int64_t period_ns() const noexcept { return period_ns_; }
  std::int64_t next_deadline_ns() const noexcept { return next_ns_; }
  std::uint64_t cycles() const noexcept { return cycles_; }
  std::uint64_t overruns() const noexcept { return overruns_; }
  // Lateness of the last wake-up behind its deadline (scheduling latency), ns.
  std::int64_t last_latency_ns() const noexcept { return last_latency_ns_; }
  std::int64_t max_latency_ns() const noexcept { return max_latency_ns_; }

 private:
  std::int64_t period_ns_ = 0;
  std::int64_t next_ns_ = 0;
  std::uint64_t cycles_ = 0;
  std::uint64_t overruns_ = 0;
  std::int64_t last_latency_ns_ = 0;
  std::int64_t max_latency_ns_ = 0;
};

// What a time base offers the firmware's run-time. All times in nanoseconds.
//   monotonic_ns()   never jumps; every deadline and timeout is on this clock;
//   realtime_ns()    the clock of the CAN receive timestamps (RxInfo::timestamp_ns), so the age
//                    of a received frame is realtime_ns() - timestamp_ns (a board whose CAN
//                    peripheral timestamps on the monotonic timer returns monotonic_ns() here);
//   sleep_until(d)   blocks until monotonic_ns() >= d (absolute, so a periodic schedule does not
//                    drift with the time a cycle takes); returns at once if d has passed.
template <class C>
concept Clock = requires(C c, const C cc, std::int64_t t) {
  { cc.monotonic_ns() } -> std::same_as<std::int64_t>;
  { cc.realtime_ns() } -> std::same_as<std::int64_t>;
  { c.sleep_until(t) } -> std::same_as<Status>;
};

// The POSIX clocks above as a Clock (link imptrack::hal_posix).
struct SystemClock {
  std::int64_t monotonic_ns() const noexcept { return hal::monotonic_ns(); }
  std::int64_t realtime_ns() const noexcept { return hal::realtime_ns(); }
  Status sleep_until(std::int64_t deadline_ns) noexcept { return hal::sleep_until(deadline_ns); }
};
static_assert(Clock<SystemClock>);

}  // namespace imptrack::hal
