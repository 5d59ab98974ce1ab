// The axis application's configuration and report types, shared by its stages
// (receiver.hpp, plausibility.hpp, supervisor.hpp) and the axis (axis.hpp).
#pragma once

#include <cstdint>

#include "imptrack/protocol/e2e.hpp"

namespace imptrack::app {

// EMCY-style fault codes (CiA 301 error code classes).
enum class FaultCode : std::uint16_t {
  kNone = 0x0000,
  kSensorTimeout = 0x8130,      // sensor data not VALID (lost, stale, corrupted) for N cycles
  kReferenceTimeout = 0x8140,   // reference data not VALID for N cycles
  kSensorImplausible = 0x7300,  // sensor value out of range or changing faster than possible
  kParameters = 0x6320,         // parameter set rejected at start-up
};

struct SupervisorConfig {
  protocol::E2EConfig e2e{};
  std::uint8_t invalid_cycles_to_safe = 3;     // N
  std::uint16_t valid_cycles_to_recover = 20;  // M
  // Plausibility, in physical units (converted to raw bus units once).
  double position_limit_m = 0.15;
  double velocity_limit_mps = 0.75;
  double pressure_limit_pa = 15e6;
  double max_position_step_m = 1e-3;  // per cycle: 1 m/s at 1 kHz, above the velocity range
  // A sensor whose position, velocity and pressure all repeat exactly for this many cycles is
  // stuck (a live, loaded hydraulic axis always moves by more than one LSB of pressure, also
  // at the valve's null); its samples stay implausible, in any state, until they change.
  // 0 disables the check.
  std::uint16_t stuck_cycles = 50;
};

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
