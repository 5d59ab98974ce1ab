#include "options.hpp"

#include <CLI/CLI.hpp>

namespace imptrack::fault_proxy {

const sil::Checker kCheck("imptrack-fault-proxy");

namespace {

std::vector<Rule> parse_all(const std::vector<std::string>& specs, const char* what, bool burst) {
  std::vector<Rule> rules;
  for (const auto& s : specs) {
    ParsedRule r = burst ? parse_burst(s) : parse_prob_rule(s, what);
    if (!r.rule) kCheck.usage(r.error);
    rules.push_back(*r.rule);
  }
  return rules;
}

}  // namespace

Options parse_options(int argc, char** argv) {
  Options o;
  Config& c = o.rules;
  double until_s = 1e30, range_pos = 0.0;
  bool stuck = false;

  using sil::with_range;
  CLI::App app{"imptrack fault-injecting CAN gateway (plant bus A <-> firmware bus B)"};
  app.add_option("--plant-bus", o.bus_a, "side A: the plant's interface")->capture_default_str();
  app.add_option("--fw-bus", o.bus_b, "side B: the firmware's interface (not side A's)")
      ->capture_default_str();
  app.add_option("--rate", c.rate_hz,
                 with_range("control rate (plant time = SENSOR frames / rate)", lim::kRate))
      ->capture_default_str();
  app.add_option("--seed", c.seed, "seed of every random decision")->capture_default_str();
  app.add_option("--from", c.from_s, with_range("fault window start", lim::kPlantTime))
      ->capture_default_str();
  auto* until_opt =
      app.add_option("--until", until_s,
                     with_range("fault window end, after --from (default: none)", lim::kPlantTime));
  app.add_option("--drop", o.drop_specs, "DIR:ID:P random drop, P in [0, 1] (repeatable)");
  app.add_option("--burst", o.burst_specs,
                 "DIR:ID:T:N drop N consecutive frames from plant time T, T in " +
                     sil::range_text(lim::kPlantTime) + ", N in " +
                     sil::range_text(lim::kBurstFrames) + " (repeatable)");
  app.add_option("--jitter-us", c.jitter_us,
                 with_range("delay every frame by U(0, J), per-ID order kept", lim::kDelayUs));
  app.add_option("--duplicate", o.dup_specs, "DIR:ID:P duplicate, P in [0, 1] (repeatable)");
  app.add_option("--duplicate-delay-us", c.dup_delay_us,
                 with_range("delay of the copy", lim::kDelayUs))
      ->capture_default_str();
  app.add_option("--bitflip", o.flip_specs, "DIR:ID:P flip one data bit, P in [0, 1] (repeatable)");
  app.add_flag("--stuck-sensor", stuck,
               "SENSOR values frozen in the window (valid CRC, counter advances)");
  auto* ro = app.add_option("--range-sensor", range_pos,
                            with_range("SENSOR position forced to this value", lim::kRangeSensor));
  app.add_option("--time-scale", c.time_scale,
                 with_range("wall-clock seconds per plant second (the plant's --time-scale): "
                            "scales the flood",
                            lim::kTimeScale));
  app.add_flag("--pace-order", c.pace_order,
               "bus-paced runs: SYNC (a2b) and STATUS (b2a) close a cycle and are never released "
               "before an earlier frame of their direction (delays stay within the cycle)");
  app.add_flag("--flood-plant-time", c.flood_plant_time,
               "flood F frames per SENSOR (plant step) instead of on the wall clock (bus-paced "
               "runs, where the wall-clock frame rate is whatever the host allows)");
  app.add_option("--flood-factor", c.flood_factor,
                 with_range("foreign-ID frames at this multiple of --rate", lim::kFloodFactor));
  app.add_option("--flood-side", o.flood_side, "a | b | both")
      ->check(CLI::IsMember({"a", "b", "both"}))
      ->capture_default_str();
  app.add_option("--idle-timeout", o.idle_timeout_s,
                 with_range("exit after this long without a frame", lim::kIdleTimeout))
      ->capture_default_str();
  app.add_option("--json", o.json_path,
                 "write what was injected as JSON (as PATH.partial, renamed at exit)");
  o.launch.add_to(app);
  kCheck.parse(app, argc, argv);
  const bool range = ro->count() > 0;
  kCheck.interface("--plant-bus", o.bus_a);
  kCheck.interface("--fw-bus", o.bus_b);
  if (o.bus_a == o.bus_b) {
    // Every forwarded frame would be received again on the same bus and forwarded again: a
    // storm that saturates the interface.
    kCheck.usage("--plant-bus and --fw-bus must be two different interfaces, got '" + o.bus_a +
                 "' for both");
  }
  kCheck.real("--rate", c.rate_hz, lim::kRate);
  kCheck.real("--from", c.from_s, lim::kPlantTime);
  if (until_opt->count() > 0) {
    kCheck.real("--until", until_s, lim::kPlantTime);
    if (!(until_s > c.from_s)) {
      kCheck.usage("--until must be after --from (" + sil::format_number(c.from_s) + " s), got " +
                   sil::format_number(until_s));
    }
    c.until_s = until_s;
  }
  kCheck.real("--jitter-us", c.jitter_us, lim::kDelayUs);
  kCheck.real("--duplicate-delay-us", c.dup_delay_us, lim::kDelayUs);
  kCheck.real("--time-scale", c.time_scale, lim::kTimeScale);
  kCheck.real("--flood-factor", c.flood_factor, lim::kFloodFactor);
  kCheck.real("--idle-timeout", o.idle_timeout_s, lim::kIdleTimeout);
  if (range) kCheck.real("--range-sensor", range_pos, lim::kRangeSensor);
  if (stuck && range) kCheck.usage("--stuck-sensor and --range-sensor exclude each other");
  if (c.flood_plant_time && !(c.flood_factor > 0)) {
    kCheck.usage("--flood-plant-time needs --flood-factor");
  }
  o.launch.check(kCheck);
  c.stuck_sensor = stuck;
  if (range) c.range_sensor_m = range_pos;
  c.flood_side = o.flood_side == "a"   ? FloodSide::kA
                 : o.flood_side == "b" ? FloodSide::kB
                                       : FloodSide::kBoth;
  c.drops = parse_all(o.drop_specs, "--drop", false);
  c.bursts = parse_all(o.burst_specs, "--burst", true);
  c.dups = parse_all(o.dup_specs, "--duplicate", false);
  c.flips = parse_all(o.flip_specs, "--bitflip", false);
  return o;
}

nlohmann::json config_json(const Options& o, const Engine& e) {
  const Config& c = o.rules;
  return {{"plant_bus", o.bus_a},
          {"fw_bus", o.bus_b},
          {"rate_hz", c.rate_hz},
          {"time_scale", c.time_scale},
          {"seed", c.seed},
          {"from_s", c.from_s},
          {"until_s", c.until_s ? *c.until_s : -1.0},
          {"from_step", e.from_step()},
          {"until_step", e.until_step() == LONG_MAX ? -1 : e.until_step()},
          {"drop", o.drop_specs},
          {"burst", o.burst_specs},
          {"jitter_us", c.jitter_us},
          {"jitter_keeps_per_id_order", true},
          {"duplicate", o.dup_specs},
          {"duplicate_delay_us", c.dup_delay_us},
          {"bitflip", o.flip_specs},
          {"stuck_sensor", c.stuck_sensor},
          {"range_sensor_m", c.range_sensor_m ? *c.range_sensor_m : 0.0},
          {"range_sensor", c.range_sensor_m.has_value()},
          {"flood_factor", c.flood_factor},
          {"flood_plant_time", c.flood_plant_time},
          {"pace_order", c.pace_order},
          {"flood_side", o.flood_side}};
}

}  // namespace imptrack::fault_proxy
