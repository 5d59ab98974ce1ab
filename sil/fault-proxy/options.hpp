// imptrack-fault-proxy's command line: the options, their ranges and cross-checks, and the
// rule specs turned into the Engine's Config. Bad input ends the program with one line naming
// the option and exit 2 (sil::Checker), before any bus is opened.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "imptrack/sil/runtime.hpp"
#include "rules.hpp"

namespace imptrack::fault_proxy {

struct Options {
  std::string bus_a = "vcan0", bus_b = "vcan1", json_path;
  double idle_timeout_s = 30.0;
  Config rules;
  // As given, for the --json configuration echo.
  std::vector<std::string> drop_specs, burst_specs, dup_specs, flip_specs;
  std::string flood_side = "both";
  sil::LaunchOptions launch;  // --sched-fifo, --mlockall, --ready-fd (checked here)
};

extern const sil::Checker kCheck;

// Parses and checks argv; exits 0 after --help, 2 on bad input.
Options parse_options(int argc, char** argv);

// The "config" object of --json.
nlohmann::json config_json(const Options& o, const Engine& e);

}  // namespace imptrack::fault_proxy
