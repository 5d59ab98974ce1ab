// POSIX implementation of imptrack/hal/clock.hpp.
#include "imptrack/hal/clock.hpp"

#include <cerrno>
#include <ctime>

namespace imptrack::hal {
namespace {

std::int64_t read_clock(clockid_t id) noexcept {
  timespec ts{};
  // clock_gettime cannot fail for these clocks with a valid pointer; 0 if it ever does.
  if (clock_gettime(id, &ts) != 0) return 0;
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerSec + static_cast<std::int64_t>(ts.tv_nsec);
}

}  // namespace

std::int64_t monotonic_ns() noexcept { return read_clock(CLOCK_MONOTONIC); }
std::int64_t realtime_ns() noexcept { return read_clock(CLOCK_REALTIME); }

Status sleep_until(std::int64_t deadline_ns) noexcept {
  if (deadline_ns < 0) return {Errc::kInvalidArgument, EINVAL, "sleep_until"};
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / kNsPerSec);
  ts.tv_nsec = static_cast<long>(deadline_ns % kNsPerSec);
  for (;;) {
    // clock_nanosleep returns the error number instead of setting errno.
    const int rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    if (rc == 0) return Status::success();
    if (rc == EINTR) continue;  // absolute deadline: simply sleep again
    return {rc == EINVAL ? Errc::kInvalidArgument : Errc::kSystem, rc, "clock_nanosleep"};
  }
}

Status PeriodicTimer::start(std::int64_t period_ns, std::int64_t first_deadline_ns) noexcept {
  if (period_ns <= 0 || first_deadline_ns < 0) {
    return {Errc::kInvalidArgument, EINVAL, "PeriodicTimer::start"};
  }
  period_ns_ = period_ns;
  next_ns_ = first_deadline_ns != 0 ? first_deadline_ns : monotonic_ns() + period_ns;
  cycles_ = 0;
  overruns_ = 0;
  last_latency_ns_ = 0;
  max_latency_ns_ = 0;
  return Status::success();
}

Status PeriodicTimer::wait(std::uint32_t* missed) noexcept {
  if (period_ns_ <= 0) return {Errc::kNotOpen, 0, "PeriodicTimer::wait"};
  std::uint32_t skipped = 0;
  const std::int64_t now = monotonic_ns();
  if (now >= next_ns_) {
    // The cycle ran past its deadline (an overrun): skip every deadline already passed and
    // wake at the next one on the grid.
    const std::int64_t late = (now - next_ns_) / period_ns_ + 1;
    next_ns_ += late * period_ns_;
    skipped = static_cast<std::uint32_t>(late);
    overruns_ += static_cast<std::uint64_t>(late);
  }
  const Status s = sleep_until(next_ns_);
  if (!s.ok()) return s;
  const std::int64_t woke = monotonic_ns();
  last_latency_ns_ = woke - next_ns_;
  if (last_latency_ns_ > max_latency_ns_) max_latency_ns_ = last_latency_ns_;
  next_ns_ += period_ns_;
  ++cycles_;
  if (missed != nullptr) *missed = skipped;
  return Status::success();
}

}  // namespace imptrack::hal
