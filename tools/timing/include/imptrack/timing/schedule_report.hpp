// The `imptrack-timing schedule` report: the message set from a DBC (and optionally a log), the
// response-time analysis of schedule.hpp, the highest control rate, and the model against what a
// candump log shows.
//
// Periods: --min-interarrival ID=US, else (with --periods-from-log) the period measured in the log
// (the mean of the periods within 0.5..1.5 x the median, as the log report's nominal period),
// else the DBC's GenMsgCycleTime (ms; BA_DEF_DEF_ default applies; 0 = none). A message with
// none of these is listed as excluded. Frame format: CAN FD if the DBC's VFrameFormat names an
// FD format (…_FD), bit-rate switching unless CANFD_BRS = 0 (and only with a data bit rate above
// the nominal one). Frames "once per control cycle" carry the message attribute ControlCycleFrame
// (nonzero); the highest control rate scales their periods (and deadlines, unless given) together.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "imptrack/timing/busload.hpp"
#include "imptrack/timing/dbc.hpp"
#include "imptrack/timing/dbc_attributes.hpp"
#include "imptrack/timing/schedule.hpp"

namespace imptrack::timing {

// Bad input to the schedule analysis (exit status 2); the message names the option or field.
struct ScheduleInputError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

struct ScheduleOptions {
  BusConfig bus;
  std::map<std::uint32_t, double> min_interarrival_us, jitter_us, deadline_us;
  ErrorModel errors;
  bool periods_from_log = false;
  std::optional<double> control_rate_hz;  // --control-rate: the control frames' period 1/rate
  std::string cycle_attribute = "GenMsgCycleTime";
  std::string control_attribute = "ControlCycleFrame";
  std::optional<std::uint32_t> request_key,
      answer_key;  // request/answer pair (default: SENSOR/COMMAND)
};

struct SetMessage {
  RtaMessage rta;
  bool extended = false, fd = false, brs = false;
  unsigned len = 8;
  FrameBits worst;         // worst-case bits (arbitration / data phase)
  double C_best_us = 0.0;  // no stuff bits at all: the shortest the frame can be
  bool control = false;    // once per control cycle: scales with the control rate
  bool deadline_given = false;
  std::string period_source;
};

struct MessageSet {
  std::vector<SetMessage> messages;
  struct Excluded {
    std::uint32_t key = 0;
    std::string name, reason;
  };
  std::vector<Excluded> excluded;
  std::vector<std::string> warnings;
  std::optional<double>
      control_period_us;  // the control frames' period (the smallest if they differ)
};

enum class FrameFormat { as_set, classic, fd };

// Worst-case and best-case (no stuffing) time of one frame, in microseconds.
void frame_times(SetMessage& m, const BusConfig& bus);

// The set from the DBC. `log_report` (an Analyzer report) supplies periods with periods_from_log
// and the IDs seen on the bus. Throws ScheduleInputError.
MessageSet build_message_set(const Dbc& dbc, const DbcAttributes& attrs, const ScheduleOptions& opt,
                             const nlohmann::json* log_report);

struct ControlRateResult {
  std::optional<double> hz;  // highest schedulable control rate
  std::string note;
};
// The highest control rate at which the whole set is schedulable, the control frames' periods
// (and deadlines unless given) set to 1 / rate, the others unchanged; frames re-timed as classic
// or FD (with BRS when the data bit rate is above the nominal) if asked. Response times only grow
// as a period shrinks, so schedulability is monotone in the rate and a bisection finds the bound
// (to 1e-9 relative).
ControlRateResult max_control_rate(const MessageSet& set, const BusConfig& bus,
                                   const RtaConfig& cfg, FrameFormat fmt);

// The whole report (see tools/timing/README.md). `log_report` and `mode` may be null.
nlohmann::json schedule_report(const MessageSet& set, const ScheduleOptions& opt,
                               const nlohmann::json* log_report, const nlohmann::json* mode);
std::string format_schedule(const nlohmann::json& report);

// "ID=NUMBER" for the repeatable options; the option name is used in the error.
std::pair<std::uint32_t, double> parse_id_value(const std::string& text, const std::string& option);
// "sporadic=US[,burst=N]".
ErrorModel parse_error_model(const std::string& text);

}  // namespace imptrack::timing
