// Plausibility stage of the axis application: is a new SENSOR sample physically possible?
//
//   range           |x_0|, |x_1|, |x_2| (the hydraulic axis's position, velocity, pressure) within
//                   the configured limits of the sensor layout (config.hpp, SensorLimits);
//   rate of change  the position step since the previous sample within the configured maximum
//                   per cycle, times the number of periods since that sample (lost samples
//                   widen the limit: OK_SOME_LOST); after WRONG_SEQUENCE there is no previous
//                   sample to compare with, so only the range applies;
//   stuck sensor    no response to excitation: position, velocity and pressure all repeating
//                   exactly while the valve command applied over that run changed by more than
//                   a live plant could absorb without one of them moving by an LSB (two
//                   consecutive blocks of `stuck_block_cycles` identical samples whose command
//                   sums differ by more than `stuck_excitation`; derivation in config.hpp).
//                   Repeating samples under a steady command (a still axis) are not a fault.
//                   Once declared, the samples stay implausible until one of them changes.
//
// Every sample that passed its CRC becomes the previous sample of the next check, plausible or
// not: otherwise one implausible jump would make every later sample implausible too. The stuck
// check runs in every supervisor state: a sensor found frozen stays implausible through fault
// resets until its values change, so a recovery cannot restart the loop on it. A sensor that
// freezes while the safe state holds 0 V is not excited and not found there; after a restart on
// it, the loop's command is the excitation, and the check finds it within two blocks of the
// command changing enough.
//
// Integer comparisons on raw bus units only (limits converted once at construction).
// Execution context: the control task, once per new sample; no allocation, bounded time.
#pragma once

#include <cstddef>
#include <cstdint>

#include "imptrack/app/config.hpp"
#include "imptrack/protocol/e2e.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/wide_mul.hpp"

namespace imptrack::app {

class Plausibility {
 public:
  // The limits are cfg.limits in the units of cfg.sensor_layout's signals (an absent signal
  // decodes as 0 and always passes its range).
  constexpr explicit Plausibility(const SupervisorConfig& cfg) noexcept
      : pos_limit_(raw_limit(cfg.limits.state[0], factor(cfg, 0))),
        vel_limit_(raw_limit(cfg.limits.state[1], factor(cfg, 1))),
        pres_limit_(raw_limit(cfg.limits.state[2], factor(cfg, 2))),
        step_limit_(raw_limit(cfg.limits.max_position_step, factor(cfg, 0))),
        block_cycles_(cfg.stuck_block_cycles > kMaxBlock ? kMaxBlock : cfg.stuck_block_cycles),
        excitation_(cfg.limits.stuck_excitation) {}

  // One new sample `s` with its E2E result (kOk, kOkSomeLost or kWrongSequence), the number of
  // samples lost before it (used with kOkSomeLost) and the raw valve command (COMMAND units)
  // applied since the previous sample. True when the sample is plausible.
  constexpr bool check(const protocol::SensorMsg& s, protocol::E2ECheck c, std::uint8_t lost,
                       std::int16_t command = 0) noexcept {
    using protocol::E2ECheck;
    const std::int32_t steps = c == E2ECheck::kOkSomeLost ? lost + 1 : 1;
    if (c == E2ECheck::kWrongSequence) have_last_ = false;
    bool plausible = in_range_and_rate(s, steps);
    if (block_cycles_ > 0) {
      const bool same = have_last_ && s.position == last_position_ &&
                        s.velocity == last_velocity_ && s.pressure == last_pressure_;
      if (same) {
        if (stuck_run_ < 0xFFFFu) ++stuck_run_;
        excitation(command, steps);
      } else {
        stuck_run_ = 0;
        stuck_ = false;
        restart_blocks();
      }
      if (stuck_) plausible = false;
    }
    last_position_ = s.position;
    last_velocity_ = s.velocity;
    last_pressure_ = s.pressure;
    have_last_ = true;
    return plausible;
  }

  // Identical samples in a row so far (0: the last sample differed from its predecessor).
  [[nodiscard]] constexpr std::uint16_t stuck_run() const noexcept { return stuck_run_; }
  // The sensor was found stuck and has not changed since.
  [[nodiscard]] constexpr bool stuck() const noexcept { return stuck_; }

  static constexpr double factor(const SupervisorConfig& cfg, std::size_t i) noexcept {
    return cfg.sensor_layout->x[i].signal.factor;
  }

  static constexpr std::int32_t raw_limit(double physical, double factor) noexcept {
    const double r = physical / factor;
    return r >= 2147483647.0 ? 2147483647 : static_cast<std::int32_t>(r);
  }

 private:
  // Block sums of 16-bit commands and their difference stay inside int32 up to 2^14 cycles.
  static constexpr std::uint16_t kMaxBlock = 16384;

  static constexpr std::int32_t abs32(std::int32_t v) noexcept {
    return v < 0 ? (v == -2147483647 - 1 ? 2147483647 : -v) : v;
  }

  // One more period of an identical run with `command` applied: block sums of the command, and
  // at each block's end the comparison with the previous block. Lost samples (steps > 1) leave
  // periods whose command is not known here: the blocks start again (detection later, never a
  // false fault).
  constexpr void excitation(std::int16_t command, std::int32_t steps) noexcept {
    if (steps != 1) {
      restart_blocks();
      return;
    }
    block_sum_ += command;
    if (++block_n_ < block_cycles_) return;
    if (have_block_) {
      const std::int32_t d = block_sum_ - last_block_sum_;
      if (d > excitation_ || d < -excitation_) stuck_ = true;
    }
    last_block_sum_ = block_sum_;
    have_block_ = true;
    block_sum_ = 0;
    block_n_ = 0;
  }

  constexpr void restart_blocks() noexcept {
    block_sum_ = 0;
    block_n_ = 0;
    have_block_ = false;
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
  std::uint16_t block_cycles_;
  std::int32_t excitation_;
  std::int32_t last_position_ = 0;
  std::int32_t last_velocity_ = 0;
  std::int32_t last_pressure_ = 0;
  bool have_last_ = false;
  std::uint16_t stuck_run_ = 0;
  std::uint16_t block_n_ = 0;
  bool have_block_ = false;
  bool stuck_ = false;
  std::int32_t block_sum_ = 0;
  std::int32_t last_block_sum_ = 0;
};

}  // namespace imptrack::app
