// imptrack-timing: period, jitter, latency, loss and bus load from a candump log.
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <optional>
#include <string>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "imptrack/timing/analyzer.hpp"
#include "imptrack/timing/cli.hpp"
#include "imptrack/timing/dbc_attributes.hpp"
#include "imptrack/timing/line_reader.hpp"
#include "imptrack/timing/log_mode.hpp"
#include "imptrack/tools/data_file.hpp"
#include "src/live.hpp"

using namespace imptrack::timing;

int schedule_main(int argc, char** argv);  // schedule_main.cpp

int main(int argc, char** argv) {
  if (argc > 1 && std::strcmp(argv[1], "schedule") == 0) return schedule_main(argc - 1, argv + 1);
  namespace cli = imptrack::timing::cli;
  CLI::App app{"imptrack-timing: period, jitter, latency, loss and bus load from a candump log"};
  app.name("imptrack-timing");
  app.footer(cli::exit_status_help());
  std::string log_path, dbc_path, json_path, plot_path,
      bitrate = "500k", data_bitrate, sensor_id = "0x101", command_id = "0x180", iface;
  std::string budget_us, headroom = "70", max_listed = "20", window;
  std::optional<double> live_s;
  std::vector<std::string> periods;
  bool decode = false, quiet = false, strict = false;
  std::string alive_sig = "AliveCounter", echo_sig = "SensorCounter";
  app.add_option("LOG", log_path,
                 "candump log (candump -l / -L, or candump -ta console output); '-' = stdin")
      ->required();
  app.add_option("--dbc", dbc_path,
                 "DBC file: signal names for --decode and the counters (a malformed BO_/SG_ line "
                 "is an error)");
  app.add_option("--bitrate", bitrate,
                 "nominal (arbitration) bit rate, 10k..8M, e.g. 500k, 1M, 250000")
      ->capture_default_str()
      ->type_name("BITRATE");
  app.add_option("--data-bitrate", data_bitrate,
                 "CAN FD data-phase bit rate (frames with BRS), >= --bitrate, <= 8M, e.g. 2M")
      ->type_name("BITRATE");
  app.add_option("--budget-us", budget_us,
                 "sensor-to-command deadline in microseconds, > 0 (deadline misses)")
      ->type_name("US");
  app.add_option("--sensor-id", sensor_id, "sensor frame ID (hex)")->capture_default_str();
  app.add_option("--command-id", command_id, "command frame ID (hex) echoing the sensor counter")
      ->capture_default_str();
  app.add_option("--alive-counter-signal", alive_sig,
                 "DBC signal name of the per-frame alive counter")
      ->capture_default_str();
  app.add_option("--sensor-counter-signal", echo_sig,
                 "DBC signal name, in the command frame, of the echoed sensor counter")
      ->capture_default_str();
  app.add_option("--period", periods,
                 "nominal period ID=MICROSECONDS, > 0 (repeatable; default: mean of the periods "
                 "within 0.5..1.5 x the median)")
      ->type_name("ID=US");
  app.add_option("--headroom", headroom,
                 "usable bus share for the max control rate, percent, (0, 100]")
      ->capture_default_str()
      ->type_name("PERCENT");
  app.add_option("--window", window,
                 "besides 1 s, the length of the busiest bus-load window, seconds, (0, 600]")
      ->type_name("S");
  app.add_option("--interface", iface, "only frames from this interface");
  app.add_flag(
      "--decode", decode,
      "print physical signal values of every frame found in the DBC (cantools decode style)");
  app.add_option("--json", json_path, "write every figure as JSON to FILE (all or nothing)")
      ->type_name("FILE");
  app.add_option(
         "--plot", plot_path,
         "write period and latency histograms as PNG (python3 + matplotlib; all or nothing)")
      ->type_name("FILE");
  app.add_option("--max-listed", max_listed,
                 "malformed lines, gaps and worst latencies listed, 0..100000")
      ->capture_default_str()
      ->type_name("N");
  app.add_flag("-q,--quiet", quiet, "no table on stdout");
  app.add_flag("--strict", strict, "exit with status 2 if any line is malformed");
  std::string mode_text = "auto", control_rate;
  app.add_option("--mode", mode_text,
                 "how the loop was paced: auto (detect), lockstep, realtime, bus-paced")
      ->capture_default_str();
  app.add_option(
         "--control-rate", control_rate,
         "plant-time control rate in Hz, (0, 1e6] (default: GenMsgCycleTime of the sensor frame)")
      ->type_name("HZ");
  app.footer(cli::exit_status_help() +
             "\nSubcommand: imptrack-timing schedule --help (worst-case response-time analysis of "
             "a DBC's frame set)");
  app.add_option(
         "--live", live_s,
         "read a live stream (e.g. candump -L vcan0 | imptrack-timing - --live 1): a summary line "
         "on stderr every SECONDS of wall-clock time, the report at end of stream or on Ctrl-C")
      ->type_name("SECONDS");
  if (const int rc = cli::parse_args(app, argc, argv); rc >= 0) return rc;
  if (const std::string e = live_s ? live::check_interval(*live_s) : std::string{}; !e.empty()) {
    fmt::print(stderr, "imptrack-timing: {}\n", e);
    return cli::kExitUsage;
  }

  AnalyzerConfig cfg;
  Dbc dbc;
  ModeHints mode_hints;
  try {
    mode_hints.given = parse_log_mode(mode_text);
    cfg.bus.bitrate = cli::parse_bitrate_option("--bitrate", bitrate);
    if (!data_bitrate.empty())
      cfg.bus.data_bitrate = cli::parse_bitrate_option("--data-bitrate", data_bitrate);
    if (cfg.bus.data_bitrate > 0 && cfg.bus.data_bitrate < cfg.bus.bitrate)
      throw cli::UsageError(
          fmt::format("--data-bitrate: {} bit/s is below --bitrate {} bit/s; the data phase of CAN "
                      "FD is at least "
                      "as fast as the arbitration phase",
                      cfg.bus.data_bitrate, cfg.bus.bitrate));
    cfg.sensor_key = cli::parse_id_option("--sensor-id", sensor_id);
    cfg.command_key = cli::parse_id_option("--command-id", command_id);
    for (const auto& p : periods) {
      const auto eq = p.find('=');
      if (eq == std::string::npos)
        throw cli::UsageError(fmt::format("--period: '{}' is not ID=MICROSECONDS", p));
      cfg.nominal_period_us[cli::parse_id_option("--period", p.substr(0, eq))] = cli::parse_number(
          "--period", p.substr(eq + 1), 0, cli::Bound::open, 3.6e9, cli::Bound::closed, "us");
    }
    if (!budget_us.empty())
      cfg.budget_us = cli::parse_number("--budget-us", budget_us, 0, cli::Bound::open, 3.6e9,
                                        cli::Bound::closed, "us");
    cfg.headroom = cli::parse_number("--headroom", headroom, 0, cli::Bound::open, 100,
                                     cli::Bound::closed, "percent") /
                   100.0;
    cfg.max_listed = cli::parse_count("--max-listed", max_listed, 0, 100'000);
    if (!window.empty()) {
      const double w =
          cli::parse_number("--window", window, 0, cli::Bound::open, 600, cli::Bound::closed, "s");
      if (w != 1.0) cfg.load_windows_s.push_back(w);
    }
    if (log_path != "-") {
      struct stat st {};
      if (::stat(log_path.c_str(), &st) != 0)
        throw cli::UsageError(
            fmt::format("LOG: cannot open '{}': {}", log_path, std::strerror(errno)));
      if (S_ISDIR(st.st_mode))
        throw cli::UsageError(
            fmt::format("LOG: '{}' is a directory; expected a candump log", log_path));
    }
    if (!json_path.empty()) cli::check_output_path("--json", json_path);
    if (!plot_path.empty()) cli::check_output_path("--plot", plot_path);
    if (!json_path.empty() && json_path == plot_path)
      throw cli::UsageError("--json and --plot name the same file");
    if (!dbc_path.empty()) {
      struct stat st {};
      if (::stat(dbc_path.c_str(), &st) != 0 || !S_ISREG(st.st_mode))
        throw cli::UsageError(fmt::format("--dbc: '{}' is not a readable file", dbc_path));
      dbc = load_dbc(dbc_path);
      for (const auto& e : dbc.errors)
        fmt::print(stderr, "imptrack-timing: {}:{}: {}\n", dbc_path, e.line, e.reason);
      if (!dbc.errors.empty())
        throw cli::UsageError(fmt::format("--dbc: '{}' has {} malformed line(s), listed above",
                                          dbc_path, dbc.errors.size()));
      if (dbc.messages.empty())
        throw cli::UsageError(fmt::format(
            "--dbc: '{}' defines no message (no BO_ line): empty or not a DBC file", dbc_path));
      cfg.dbc = &dbc;
      if (const Message* sync = dbc.find_by_name("SYNC")) mode_hints.sync_key = sync->key();
      const auto cycle =
          load_dbc_attributes(dbc_path).message_value("GenMsgCycleTime", cfg.sensor_key);
      if (cycle && !cycle->is_text && cycle->number > 0) {
        mode_hints.control_period_us = cycle->number * 1000.0;
        mode_hints.control_period_source = "GenMsgCycleTime of the sensor frame";
      }
    }
    if (!control_rate.empty()) {
      mode_hints.control_period_us =
          1e6 / cli::parse_number("--control-rate", control_rate, 0, cli::Bound::open, 1e6,
                                  cli::Bound::closed, "Hz");
      mode_hints.control_period_source = "--control-rate";
    }
    mode_hints.sensor_key = cfg.sensor_key;
    mode_hints.command_key = cfg.command_key;
    if (decode && !cfg.dbc) throw cli::UsageError("--decode needs --dbc");
  } catch (const std::exception& e) {
    fmt::print(stderr, "imptrack-timing: {}\n", e.what());
    return cli::kExitUsage;
  }
  cfg.interface = iface;
  cfg.alive_counter_signal = alive_sig;
  cfg.command_counter_signal = echo_sig;

  std::FILE* in = log_path == "-" ? stdin : std::fopen(log_path.c_str(), "rb");
  if (!in) {
    fmt::print(stderr, "imptrack-timing: LOG: cannot open '{}': {}\n", log_path,
               std::strerror(errno));
    return cli::kExitUsage;
  }
  Analyzer an(cfg);
  std::uint64_t too_long = 0;
  std::string out;
  const auto on_line = [&](std::string_view line, std::uint64_t no, bool over_long) {
    if (over_long) {
      // Feed something the parser rejects so the line is counted and listed as malformed.
      an.add_line("line longer than 64 KiB", no);
      return;
    }
    const Frame* f = an.add_line(line, no);
    if (decode && f && !f->error && !f->remote) {
      if (const Message* m = cfg.dbc->find(f->key())) {
        out = decode_frame(line, *f, *m);
        out += '\n';
        std::fwrite(out.data(), 1, out.size(), stdout);
      }
    }
  };
  // --live: poll the descriptor and summarise as frames arrive; a signal ends the stream.
  const bool ok = live_s ? !live::run(fileno(in), *live_s, an, on_line, too_long, stderr).read_error
                         : for_each_line(in, on_line, too_long);
  if (in != stdin) std::fclose(in);
  if (!ok) {
    fmt::print(stderr, "imptrack-timing: read error on '{}'\n", log_path);
    return cli::kExitFailed;
  }

  nlohmann::json report = an.report();
  report["log"] = log_path;
  report["lines_too_long"] = too_long;
  report["mode"] = log_mode(report, mode_hints);
  if (!quiet) std::fputs(format_table(report).c_str(), stdout);
  std::fflush(stdout);
  for (const auto& w : report["warnings"])
    fmt::print(stderr, "imptrack-timing: warning: {}\n", w.get<std::string>());

  if (strict && report["malformed_lines"].get<std::uint64_t>() > 0) {  // bad input: no output file
    fmt::print(stderr,
               "imptrack-timing: --strict: {} malformed line(s) in '{}'; no output file written\n",
               report["malformed_lines"].get<std::uint64_t>(), log_path);
    return cli::kExitUsage;
  }
  // Outputs are all or nothing (the plot is drawn from the temporary JSON).
  return cli::write_outputs("imptrack-timing", report.dump(2) + "\n", json_path, plot_path,
                            "IMPTRACK_TIMING_PLOT_SCRIPT",
                            imptrack::tools::data_file("plot_timing.py"));
}
