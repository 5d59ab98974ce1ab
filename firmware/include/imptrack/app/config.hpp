// The axis application's configuration and report types, shared by its stages
// (receiver.hpp, plausibility.hpp, supervisor.hpp) and the axis (axis.hpp).
#pragma once

#include <cstdint>

#include "imptrack/protocol/e2e.hpp"
#include "imptrack/protocol/messages.hpp"

namespace imptrack::app {

// EMCY-style fault codes (CiA 301 error code classes).
enum class FaultCode : std::uint16_t {
  kNone = 0x0000,
  kSensorTimeout = 0x8130,      // sensor data not VALID (lost, stale, corrupted) for N cycles
  kReferenceTimeout = 0x8140,   // reference data not VALID for N cycles
  kSensorImplausible = 0x7300,  // sensor value out of range or changing faster than possible
  kParameters = 0x6320,         // parameter set rejected at start-up
  // The parameter set needs a SENSOR signal the sensor layout does not provide (full-state
  // feedback on a frame without one of the states): refused at start-up, never runs, no fault
  // reset clears it (a different build or configuration is needed).
  kSensorLayout = 0x6330,
};

// The `stuck_excitation` threshold (raw command LSB x cycles) for blocks of `block_cycles`
// periods of `period_s` seconds, from the derivation at SupervisorConfig::stuck_block_cycles
// (evaluated at compile time or once at start-up, never in the control cycle).
constexpr std::int32_t stuck_excitation_bound(double period_s,
                                              std::uint16_t block_cycles) noexcept {
  constexpr double kKfMin = 1.02, kKv = 0.0406e-3, kArea = 6.33e-4, kVolume = 4.68e-4;
  constexpr double kBetaMin = 550e6, kKtpMax = 9.5e-11;
  constexpr double kDx = protocol::SensorMsg::kPosition.factor;
  constexpr double kDp = protocol::SensorMsg::kPressure.factor;
  constexpr double kDu = protocol::CommandMsg::kValveVoltage.factor;
  constexpr double kMargin = 2.0;
  const double volume = 2.0 * kArea * kDx + 2.0 * kVolume / (4.0 * kBetaMin) * kDp +
                        kKtpMax * kDp * block_cycles * period_s;
  const double raw = kMargin * volume / (kKfMin * kKv) / (kDu * period_s);
  const auto whole = static_cast<std::int32_t>(raw);
  return whole < raw ? whole + 1 : whole;
}

// The default: 1 kHz, blocks of 25 cycles (a constant, so no floating point at run time).
inline constexpr std::int32_t kStuckExcitation1kHz = stuck_excitation_bound(1e-3, 25);

// The same bound for the DC motor of tools/design/specs/dc_motor.toml with its SENSOR layout
// (protocol::kDcMotorSensor). The armature's voltage balance L i' = u - R i - K omega,
// integrated over two consecutive blocks W1, W2 of w periods T and subtracted:
//   I2 - I1 = L (i2 - 2 i1 + i0) + R (int_W2 i - int_W1 i) + K (theta2 - 2 theta1 + theta0).
// Identical raw samples put theta0..theta2 in one angle LSB cell and the current in one current
// LSB cell, so a live motor whose samples repeat satisfies
//   |I2 - I1| < 2 L di + R_max di w T + 2 K dtheta,
// di = 4 mA, dtheta = 1 urad, L = 2.75e-6 H, R_max = 5.26 ohm (100 degC), K = 0.0274 V s/rad:
// 2.2e-8 + 5.26e-4 + 5.5e-8 = 5.26e-4 V s at T = 1 ms, w = 25. With the same factor 2 as the
// hydraulic bound (the command's one period over the bus at the block edges) and in raw command
// x cycles (5e-7 V s): 2 x 5.26e-4 / 5e-7 = 2105.
constexpr std::int32_t dc_motor_stuck_excitation_bound(double period_s,
                                                       std::uint16_t block_cycles) noexcept {
  constexpr double kL = 2.75e-6, kRMax = 5.26, kK = 0.0274;
  constexpr double kDtheta = protocol::kDcMotorSensor.x[0].signal.factor;
  constexpr double kDi = protocol::kDcMotorSensor.x[2].signal.factor;
  constexpr double kDu = protocol::CommandMsg::kValveVoltage.factor;
  constexpr double kMargin = 2.0;
  const double volt_s = 2.0 * kL * kDi + kRMax * kDi * block_cycles * period_s + 2.0 * kK * kDtheta;
  const double raw = kMargin * volt_s / (kDu * period_s);
  const auto whole = static_cast<std::int32_t>(raw);
  return whole < raw ? whole + 1 : whole;
}

// Plausibility limits of one sensor layout, in its physical units (state i in the unit of the
// layout's signal i), converted to raw bus units once at construction.
struct SensorLimits {
  double state[protocol::kSensorStates];  // |x_i| above this is implausible
  double max_position_step;               // per cycle, in the unit of x_0
  std::int32_t stuck_excitation;  // raw command x cycles (SupervisorConfig::stuck_block_cycles)
};

// The hydraulic axis: +-0.15 m stroke, 0.75 m/s, 15 MPa; a position step of 1 mm per cycle
// (1 m/s at 1 kHz, above the velocity range).
inline constexpr SensorLimits kHydraulicLimits{{0.15, 0.75, 15e6}, 1e-3, kStuckExcitation1kHz};

// The DC motor (tools/design/specs/dc_motor.toml, |u| <= 12 V): +-2 rad (the reference spans
// 0.5..1.5 rad; the layout carries +-2.097), 480 rad/s (the no-load speed at 12 V is
// 12 / K = 438 rad/s), 6.5 A (a reversal at no-load speed drives (12 + 12) / 4 ohm = 6 A, the
// most the supply can), and an angle step of 0.5 rad per cycle (500 rad/s at 1 kHz, above the
// speed limit).
inline constexpr SensorLimits kDcMotorLimits{
    {2.0, 480.0, 6.5}, 0.5, dc_motor_stuck_excitation_bound(1e-3, 25)};

struct SupervisorConfig {
  protocol::E2EConfig e2e{};
  std::uint8_t invalid_cycles_to_safe = 3;     // N
  std::uint16_t valid_cycles_to_recover = 20;  // M
  // The SENSOR frame's layout (which signals, where, at what resolution) and the signals the
  // parameter set needs (a set needing one the layout does not provide is refused at start-up:
  // FaultCode::kSensorLayout).
  const protocol::SensorLayout* sensor_layout = &protocol::kHydraulicSensor;
  protocol::SignalMask required_signals = protocol::kAllSignals;
  // Plausibility, in the layout's physical units (converted to raw bus units once). The stuck
  // check's threshold is SensorLimits::stuck_excitation.
  SensorLimits limits = kHydraulicLimits;
  // Stuck sensor: "no response to excitation". Samples whose position, velocity and pressure
  // all repeat exactly are only a fault when, over that run, the loop commanded a valve change
  // that a live plant must have answered by more than one LSB. The run is cut into blocks of
  // `stuck_block_cycles` samples; at the end of each block from the second on, the sum of the
  // raw valve commands (COMMAND LSB 0.5 mV) applied over it is compared with the previous
  // block's sum: a difference above `limits.stuck_excitation` (raw command x cycles) declares the
  // sensor stuck, and its samples stay implausible, in any state, until they change. A still
  // axis (repeating samples with a steady command: standstill, a step reference, a turning
  // point of a sinusoid, the safe state's 0 V) is not a fault. 0 cycles disables the check.
  std::uint16_t stuck_block_cycles = 25;
  // Derivation of the threshold, from the plant's flow continuity (the third row of the
  // model):  (V / 4 beta) P' = K_f k_v u - A v - K_tp P.  Integrated over two consecutive
  // blocks W1 = [t0, t1], W2 = [t1, t2] of w periods T and subtracted, the leakage P t cancels
  // up to the pressure's spread:
  //   K_f k_v (I2 - I1) = A (x2 - 2 x1 + x0) + (V / 4 beta) (P2 - 2 P1 + P0)
  //                       + K_tp (int_W2 P - int_W1 P),        I_j = int_Wj u dt.
  // Identical raw samples put x0..x2 in one position LSB cell and P0..P2 in one pressure LSB
  // cell, so a live plant whose samples repeat satisfies
  //   K_f k_v |I2 - I1| < 2 A dx + 2 (V / 4 beta) dP + K_tp dP w T,
  // dx = 1e-7 m, dP = 250 Pa (SENSOR LSBs), with the worst corner of the parameter box:
  // K_f = 1.02 m^2/s (smallest), k_v = 0.0406e-3 m/V, A = 6.33e-4 m^2, V = 4.68e-4 m^3,
  // beta = 550e6 Pa (softest), K_tp = 9.5e-11 m^3/(Pa s) (largest). At T = 1 ms, w = 25:
  // 1.27e-10 + 1.06e-10 + 5.94e-10 = 8.27e-10 m^3, over K_f k_v = 4.14e-5 m^3/(V s):
  // 2.00e-5 V s. A factor 2 covers what the linear model leaves out: a valve flow gain down
  // to half its nominal value (an orifice's sqrt(1 - |P_L| / P_s) at |P_L| <= 0.75 P_s), and
  // the block edges shifted by the one period the command takes over the bus (the sums here
  // hold the command sent before each sample). In raw command x cycles
  // (0.5 mV x 1 ms = 5e-7 V s): 2 x 2.00e-5 / 5e-7 = 79.9, so 80. Both the block length and
  // the threshold assume the 1 kHz control period; stuck_excitation_bound() gives the
  // threshold for another period or block length. This is the hydraulic layout's threshold
  // (kHydraulicLimits); another plant has its own derivation (dc_motor_stuck_excitation_bound).
};

// The supervisor configuration of a sensor layout with its limits and the signals a parameter
// set needs (the other fields at their defaults).
constexpr SupervisorConfig supervisor_config(const protocol::SensorLayout& layout,
                                             const SensorLimits& limits,
                                             protocol::SignalMask required) noexcept {
  SupervisorConfig c{};
  c.sensor_layout = &layout;
  c.limits = limits;
  c.required_signals = required;
  return c;
}

struct AxisCounters {
  std::uint32_t cycles = 0;
  std::uint32_t sensor_ok = 0;  // SENSOR frames that passed length + CRC
  std::uint32_t reference_ok = 0;
  std::uint32_t commands = 0;
  std::uint32_t crc_errors = 0;       // CRC mismatch on a known ID: corrupted, dropped
  std::uint32_t wrong_length = 0;     // DLC != 8 on a known ID: dropped
  std::uint32_t foreign_ids = 0;      // frames with IDs this node does not consume: ignored
  std::uint32_t sensor_lost = 0;      // sum of counter gaps (OK_SOME_LOST / WRONG_SEQUENCE)
  std::uint32_t sensor_repeated = 0;  // REPEATED: same counter again (duplicate, stuck sender)
  std::uint32_t no_new_data = 0;      // cycles without a new SENSOR
  std::uint32_t implausible = 0;      // samples failing range or rate checks
  std::uint32_t safe_state_entries = 0;
  std::uint32_t recoveries = 0;
  std::uint32_t saturated = 0;        // steps with |u| clipped
  std::uint32_t reference_stale = 0;  // SENSOR(k) without REFERENCE(k) (counters differ)
};

}  // namespace imptrack::app
