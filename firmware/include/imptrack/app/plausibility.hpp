// Plausibility stage of the axis application: is a new SENSOR sample physically possible?
//
//   range           |position|, |velocity|, |pressure| within the configured limits;
//   rate of change  the position step since the previous sample within the configured maximum
//                   per cycle, times the number of periods since that sample (lost samples
//                   widen the limit: OK_SOME_LOST); after WRONG_SEQUENCE there is no previous
//                   sample to compare with, so only the range applies;
//   stuck sensor    position, velocity and pressure all repeating exactly for `stuck_cycles`
//                   samples in a row (a live, loaded axis always moves by more than one LSB).
//
// Every sample that passed its CRC becomes the previous sample of the next check, plausible or
// not: otherwise one implausible jump would make every later sample implausible too. The stuck
// count runs in every supervisor state, so a sensor frozen while the axis stood in the safe
// state cannot count as valid data for a recovery.
//
// Integer comparisons on raw bus units only (limits converted once at construction).
// Execution context: the control task, once per new sample; no allocation, bounded time.
#pragma once

#include <cstdint>

#include "imptrack/app/config.hpp"
#include "imptrack/protocol/e2e.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/wide_mul.hpp"

namespace imptrack::app {

class Plausibility {
 public:
  constexpr explicit Plausibility(const SupervisorConfig& cfg) noexcept
      : pos_limit_(raw_limit(cfg.position_limit_m, protocol::SensorMsg::kPosition.factor)),
        vel_limit_(raw_limit(cfg.velocity_limit_mps, protocol::SensorMsg::kVelocity.factor)),
        pres_limit_(raw_limit(cfg.pressure_limit_pa, protocol::SensorMsg::kPressure.factor)),
        step_limit_(raw_limit(cfg.max_position_step_m, protocol::SensorMsg::kPosition.factor)),
        stuck_cycles_(cfg.stuck_cycles) {}

  // One new sample `s` with its E2E result (kOk, kOkSomeLost or kWrongSequence) and the number
  // of samples lost before it (used with kOkSomeLost). True when the sample is plausible.
  constexpr bool check(const protocol::SensorMsg& s, protocol::E2ECheck c,
                       std::uint8_t lost) noexcept {
    using protocol::E2ECheck;
    const std::int32_t steps = c == E2ECheck::kOkSomeLost ? lost + 1 : 1;
    if (c == E2ECheck::kWrongSequence) have_last_ = false;
    bool plausible = in_range_and_rate(s, steps);
    if (stuck_cycles_ > 0) {
      const bool same = have_last_ && s.position == last_position_ &&
                        s.velocity == last_velocity_ && s.pressure == last_pressure_;
      stuck_run_ = same ? static_cast<std::uint16_t>(stuck_run_ + 1u) : 0;
      if (stuck_run_ >= stuck_cycles_) plausible = false;
    }
    last_position_ = s.position;
    last_velocity_ = s.velocity;
    last_pressure_ = s.pressure;
    have_last_ = true;
    return plausible;
  }

  // Identical samples in a row so far (0: the last sample differed from its predecessor).
  [[nodiscard]] constexpr std::uint16_t stuck_run() const noexcept { return stuck_run_; }

  static constexpr std::int32_t raw_limit(double physical, double factor) noexcept {
    const double r = physical / factor;
    return r >= 2147483647.0 ? 2147483647 : static_cast<std::int32_t>(r);
  }

 private:
  static constexpr std::int32_t abs32(std::int32_t v) noexcept {
    return v < 0 ? (v == -2147483647 - 1 ? 2147483647 : -v) : v;
  }

  constexpr bool in_range_and_rate(const protocol::SensorMsg& s,
                                   std::int32_t steps) const noexcept {
    if (abs32(s.position) > pos_limit_ || abs32(s.velocity) > vel_limit_ ||
        abs32(s.pressure) > pres_limit_) {
      return false;
    }
    if (have_last_) {
      const std::int64_t step = std::int64_t{s.position} - last_position_;
      const std::int64_t limit = wide_mul(step_limit_, steps);  // exact; no __muldi3 on ARMv6-M
      if (step > limit || step < -limit) return false;
    }
    return true;
  }

  std::int32_t pos_limit_, vel_limit_, pres_limit_, step_limit_;
  std::uint16_t stuck_cycles_;
  std::int32_t last_position_ = 0;
  std::int32_t last_velocity_ = 0;
  std::int32_t last_pressure_ = 0;
  bool have_last_ = false;
  std::uint16_t stuck_run_ = 0;
};

}  // namespace imptrack::app
