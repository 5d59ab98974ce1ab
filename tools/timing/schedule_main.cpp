// imptrack-timing schedule: worst-case response-time analysis of the DBC's frame set, the highest
// control rate, and the model against a candump log.
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "imptrack/timing/analyzer.hpp"
#include "imptrack/timing/cli.hpp"
#include "imptrack/timing/dbc_attributes.hpp"
#include "imptrack/timing/line_reader.hpp"
#include "imptrack/timing/log_mode.hpp"
#include "imptrack/timing/schedule_report.hpp"
#include "imptrack/tools/data_file.hpp"

using namespace imptrack::timing;

namespace {

constexpr const char* kAssumptions = R"(
Model (Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN) schedulability analysis: refuted,
revisited and revised", Real-Time Systems 35(3), 2007; the revised analysis):
  - one bus; non-preemptive fixed priorities by identifier; every node always offers its
    highest-priority pending frame (no FIFO transmit queues);
  - message m queued at most once per T_m (GenMsgCycleTime, --min-interarrival, or the period
    measured in --log with --periods-from-log), up to J_m (--jitter) after its arrival;
    releases independent (no offsets), so request/answer chains are analysed pessimistically;
  - C_m with worst-case bit stuffing (3-bit intermission included; CAN FD: arbitration phase at
    --bitrate, data phase at --data-bitrate with BRS); tau_bit = one nominal bit;
  - blocking B_m = the longest lower-priority frame; R_m = the maximum over every instance q of
    the level-m busy period of J_m + w_m(q) - q T_m + C_m; deadline D_m = T_m unless --deadline;
  - no errors on the bus unless --error-model sporadic=T_ERROR_US[,burst=N]: then
    E(t) = (N + ceil(t / T_ERROR) - 1) (31 tau_bit + the longest frame of priority >= m).
Frames marked once per control cycle (message attribute ControlCycleFrame = 1) scale together for
the highest control rate (classic and CAN FD). With --log: per ID the observed period deviation
against its bound R - C_min, the answer's delay after its request against R of the answer, and a
flag with an explanation wherever an observation exceeds its bound.
)";

}  // namespace

int schedule_main(int argc, char** argv) {
  namespace cli = imptrack::timing::cli;
  CLI::App app{
      "imptrack-timing schedule: worst-case response times of a CAN frame set from its DBC"};
  app.name("imptrack-timing schedule");
  app.footer(std::string(kAssumptions) + cli::exit_status_help() +
             "\nHere a run whose frame set is not schedulable is a requirement missed: exit 1.");
  std::string dbc_path, bitrate = "500k", data_bitrate, log_path, json_path, plot_path, error_model,
                        mode_text = "auto", request_id, answer_id,
                        control_attr = "ControlCycleFrame";
  std::vector<std::string> min_ia, jitter, deadline;
  bool periods_from_log = false, quiet = false;
  std::optional<double> control_rate;
  app.add_option(
      "--dbc", dbc_path,
      "DBC file: frames, GenMsgCycleTime (ms), VFrameFormat/CANFD_BRS, ControlCycleFrame");
  app.add_option("--bitrate", bitrate,
                 "nominal (arbitration) bit rate, 10k..8M, e.g. 125k, 500k, 1M")
      ->capture_default_str();
  app.add_option("--data-bitrate", data_bitrate,
                 "CAN FD data-phase bit rate (>= --bitrate, <= 8M), e.g. 2M");
  app.add_option("--log", log_path,
                 "candump log (candump -L): observations next to the bounds; '-' = stdin");
  app.add_flag("--periods-from-log", periods_from_log,
               "take each ID's period from the log (mean of the regular periods)");
  app.add_option(
      "--min-interarrival", min_ia,
      "ID=US: minimum inter-arrival of an event-driven message (repeatable; replaces its period)");
  app.add_option("--jitter", jitter, "ID=US: queuing jitter J (repeatable; default 0)");
  app.add_option("--deadline", deadline, "ID=US: deadline D (repeatable; default D = T)");
  app.add_option("--error-model", error_model,
                 "sporadic=T_ERROR_US[,burst=N]: Davis et al.'s simple error term");
  app.add_option("--mode", mode_text, "how the log was paced: auto, lockstep, realtime, bus-paced")
      ->capture_default_str();
  app.add_option(
      "--request-id", request_id,
      "request frame of the request/answer pair (default: DBC message SENSOR, else 0x101)");
  app.add_option(
      "--answer-id", answer_id,
      "answer frame echoing the request's counter (default: DBC message COMMAND, else 0x180)");
  app.add_option(
         "--control-rate", control_rate,
         "HZ: period of the frames sent once per control cycle (default: their GenMsgCycleTime)")
      ->check(CLI::Range(1e-3, 1e6));
  app.add_option("--control-attribute", control_attr,
                 "message attribute marking frames sent once per control cycle")
      ->capture_default_str();
  app.add_option("--json", json_path, "write the report as JSON");
  app.add_option("--plot", plot_path, "PNG: R against T per ID (python3 + matplotlib)");
  app.add_flag("-q,--quiet", quiet, "no text report on stdout");
  if (const int rc = cli::parse_args(app, argc, argv); rc >= 0) return rc;

  ScheduleOptions opt;
  opt.control_attribute = control_attr;
  opt.control_rate_hz = control_rate;
  Dbc dbc;
  DbcAttributes attrs;
  std::optional<LogMode> given_mode;
  try {
    opt.bus.bitrate = cli::parse_bitrate_option("--bitrate", bitrate);
    if (!data_bitrate.empty()) {
      opt.bus.data_bitrate = cli::parse_bitrate_option("--data-bitrate", data_bitrate);
      if (opt.bus.data_bitrate < opt.bus.bitrate)
        throw ScheduleInputError(
            fmt::format("--data-bitrate: {} bit/s is below the nominal --bitrate {} bit/s",
                        opt.bus.data_bitrate, opt.bus.bitrate));
    }
    if (dbc_path.empty() && !periods_from_log)
      throw ScheduleInputError("--dbc is required (or --log LOG --periods-from-log)");
    if (periods_from_log && log_path.empty())
      throw ScheduleInputError("--periods-from-log needs --log LOG");
    for (const auto& s : min_ia)
      opt.min_interarrival_us.insert(parse_id_value(s, "--min-interarrival"));
    for (const auto& s : jitter) opt.jitter_us.insert(parse_id_value(s, "--jitter"));
    for (const auto& s : deadline) opt.deadline_us.insert(parse_id_value(s, "--deadline"));
    if (!error_model.empty()) opt.errors = parse_error_model(error_model);
    try {
      given_mode = parse_log_mode(mode_text);
    } catch (const std::invalid_argument& e) {
      throw ScheduleInputError(e.what());
    }
    opt.periods_from_log = periods_from_log;
    if (!dbc_path.empty()) {
      std::ifstream probe(dbc_path);
      if (!probe)
        throw ScheduleInputError(
            fmt::format("--dbc: cannot open '{}': {}", dbc_path, std::strerror(errno)));
      dbc = load_dbc(dbc_path);
      attrs = load_dbc_attributes(dbc_path);
      for (const auto& e : dbc.errors)
        fmt::print(stderr, "imptrack-timing schedule: {}:{}: {}\n", dbc_path, e.line, e.reason);
      for (const auto& e : attrs.errors)
        fmt::print(stderr, "imptrack-timing schedule: {}:{}: {}\n", dbc_path, e.line, e.reason);
      if (!dbc.errors.empty() || !attrs.errors.empty())
        throw ScheduleInputError(fmt::format("--dbc: '{}' has {} malformed line(s), listed above",
                                             dbc_path, dbc.errors.size() + attrs.errors.size()));
      if (dbc.messages.empty())
        throw ScheduleInputError(fmt::format(
            "--dbc: '{}' defines no message (no BO_ line): empty or not a DBC file", dbc_path));
    }
    auto pick = [&](const std::string& given, const char* name, std::uint32_t fallback,
                    const char* option) {
      if (!given.empty()) {
        try {
          return parse_id_key(given);
        } catch (const std::exception&) {
          throw ScheduleInputError(fmt::format("{}: '{}' is not a CAN ID", option, given));
        }
      }
      const Message* m = dbc.find_by_name(name);
      return m ? m->key() : fallback;
    };
    if (!json_path.empty()) cli::check_output_path("--json", json_path);
    if (!plot_path.empty()) cli::check_output_path("--plot", plot_path);
    if (!json_path.empty() && json_path == plot_path)
      throw ScheduleInputError("--json and --plot name the same file");
    opt.request_key = pick(request_id, "SENSOR", 0x101, "--request-id");
    opt.answer_key = pick(answer_id, "COMMAND", 0x180, "--answer-id");
  } catch (const std::exception& e) {
    fmt::print(stderr, "imptrack-timing schedule: {}\n", e.what());
    return 2;
  }

  std::optional<nlohmann::json> log_report, mode;
  if (!log_path.empty()) {
    AnalyzerConfig cfg;
    cfg.bus = opt.bus;
    cfg.dbc = dbc_path.empty() ? nullptr : &dbc;
    cfg.sensor_key = *opt.request_key;
    cfg.command_key = *opt.answer_key;
    cfg.max_listed = 5;
    if (!periods_from_log) {
      // The model's periods as the log's nominal ones: deviations are then against T.
      for (const auto& m : dbc.messages) {
        const auto cyc = attrs.message_value(opt.cycle_attribute, m.key());
        if (cyc && !cyc->is_text && cyc->number > 0)
          cfg.nominal_period_us[m.key()] = cyc->number * 1000.0;
      }
      for (const auto& [k, v] : opt.min_interarrival_us) cfg.nominal_period_us[k] = v;
    }
    std::FILE* in = log_path == "-" ? stdin : std::fopen(log_path.c_str(), "rb");
    if (!in) {
      fmt::print(stderr, "imptrack-timing schedule: --log: cannot open '{}': {}\n", log_path,
                 std::strerror(errno));
      return 2;
    }
    Analyzer an(cfg);
    std::uint64_t too_long = 0;
    const bool ok = for_each_line(
        in,
        [&](std::string_view line, std::uint64_t no, bool over_long) {
          // An over-long line is fed as text the parser rejects, so it is counted as malformed.
          an.add_line(over_long ? std::string_view("line longer than 64 KiB") : line, no);
        },
        too_long);
    if (in != stdin) std::fclose(in);
    if (!ok) {
      fmt::print(stderr, "imptrack-timing schedule: read error on '{}'\n", log_path);
      return 1;
    }
    log_report = an.report();
    if (log_report->value("frames", 0) == 0) {
      fmt::print(stderr, "imptrack-timing schedule: --log: '{}' holds no CAN frames\n", log_path);
      return 2;
    }
    if (log_report->value("fd_frames", 0) > 0 && opt.bus.data_bitrate <= 0)
      fmt::print(stderr,
                 "imptrack-timing schedule: warning: the log has {} CAN FD frames and no "
                 "--data-bitrate: their data "
                 "phase is timed at the nominal rate\n",
                 log_report->value("fd_frames", 0));
  }

  MessageSet set;
  try {
    set = build_message_set(dbc, attrs, opt, log_report ? &*log_report : nullptr);
  } catch (const std::exception& e) {
    fmt::print(stderr, "imptrack-timing schedule: {}\n", e.what());
    return 2;
  }
  if (log_report) {
    ModeHints hints;
    hints.given = given_mode;
    hints.sensor_key = *opt.request_key;
    hints.command_key = *opt.answer_key;
    if (const Message* s = dbc.find_by_name("SYNC")) hints.sync_key = s->key();
    if (set.control_period_us) {
      hints.control_period_us = *set.control_period_us;
      hints.control_period_source = "the period of the ControlCycleFrame frames";
    }
    mode = log_mode(*log_report, hints);
    if (periods_from_log && !wall_clock_is_loop_time(*mode))
      set.warnings.push_back(
          "--periods-from-log on a " + mode->value("mode", std::string()) +
          " log: the measured periods are the simulation's speed, not the loop's");
  }
  nlohmann::json report;
  try {
    report =
        schedule_report(set, opt, log_report ? &*log_report : nullptr, mode ? &*mode : nullptr);
  } catch (const std::exception& e) {
    fmt::print(stderr, "imptrack-timing schedule: {}\n", e.what());
    return 2;
  }
  report["dbc"] = dbc_path.empty() ? nlohmann::json(nullptr) : nlohmann::json(dbc_path);
  report["log"] = log_path.empty() ? nlohmann::json(nullptr) : nlohmann::json(log_path);
  if (!quiet) std::fputs(format_schedule(report).c_str(), stdout);

  // Outputs are all or nothing, as for the log report.
  if (const int rc = cli::write_outputs("imptrack-timing schedule", report.dump(2) + "\n",
                                        json_path, plot_path, "IMPTRACK_SCHEDULE_PLOT_SCRIPT",
                                        imptrack::tools::data_file("plot_schedule.py"));
      rc != cli::kExitOk)
    return rc;
  return report["schedulable"].get<bool>() ? cli::kExitOk : cli::kExitFailed;
}
