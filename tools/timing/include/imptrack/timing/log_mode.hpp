// What a log's timestamps mean. A candump log records wall-clock time; whether that is the
// control loop's time depends on how the loop was paced:
//   realtime   the senders run on clocks: wall-clock periods and latencies are the loop's timing;
//   lockstep   the plant advances when COMMAND(k) has arrived: wall-clock periods are the
//              simulation's speed, the loop's period exists only in plant time;
//   bus-paced  a SYNC frame per plant step triggers the cycle, a STATUS closes it: as lockstep,
//              the wall clock shows the simulation's speed.
// In the last two the frames still carry plant time: one SENSOR (or SYNC) per plant step, its
// alive counter numbers the steps (losses show as counter jumps), the COMMAND echoes the SENSOR
// counter it answers. log_mode() detects or takes the mode and gives that plant-time view.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace imptrack::timing {

enum class LogMode { unknown, realtime, lockstep, bus_paced };

std::string_view mode_name(LogMode m);
// "auto" -> nullopt; "lockstep", "realtime", "bus-paced". Throws std::invalid_argument.
std::optional<LogMode> parse_log_mode(std::string_view s);

struct ModeHints {
  std::optional<LogMode> given;      // --mode
  std::uint32_t sensor_key = 0x101;  // the frame that starts a plant step
  std::uint32_t command_key = 0x180;
  std::optional<std::uint32_t> sync_key;    // SYNC frame (bus-paced), e.g. from the DBC
  std::optional<double> control_period_us;  // plant-time control period (DBC or --control-rate)
  std::string control_period_source;        // where it came from, for the report
};

// The "mode" section from an Analyzer report: {"mode", "source": "given"|"detected",
// "reason", "wall_clock": "...", "plant_time": {...} | null}.
nlohmann::json log_mode(const nlohmann::json& report, const ModeHints& hints);
// Text lines for the top of a report.
std::string format_log_mode(const nlohmann::json& mode);
// True if the wall-clock figures are the loop's timing (realtime or unknown).
bool wall_clock_is_loop_time(const nlohmann::json& mode);

}  // namespace imptrack::timing
