// imptrack-plant's options: registration (in --help order) and the checks.
#include "options.hpp"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace imptrack::plant {

void add_options(CLI::App& app, Options& o) {
  using imptrack::sil::with_range;
  app.add_option("--bus", o.bus, "CAN interface")->capture_default_str();
  app.add_option("--scenario", o.scenario, "min | nominal | max | v0..v7 (box vertices)")
      ->capture_default_str();
  app.add_option("--q", o.q_text,
                 "explicit q: beta,ktp,kf (overrides --scenario); each within ten times the box "
                 "of Table 2 (outside the box: a warning)");
  app.add_option("--name", o.name, "scenario name in outputs (default: the scenario)");
  app.add_option("--rate", o.rate_hz, with_range("control rate", lim::kRate))
      ->capture_default_str();
  app.add_option("--duration", o.duration_s, with_range("simulated time", lim::kDuration))
      ->capture_default_str();
  app.add_option("--delay", o.delay, "lockstep: samples between SENSOR(k) and its command acting")
      ->check(CLI::IsMember({0, 1}))
      ->capture_default_str();
  app.add_flag("--realtime", o.realtime, "absolute deadlines; commands applied on arrival");
  app.add_flag("--sync-frames", o.sync_frames,
               "plant time, paced by the bus: after REFERENCE(k) and SENSOR(k) send SYNC(k) (the "
               "firmware's cycle trigger, imptrack-fw-sil --sync frame) and end the period when "
               "the firmware's STATUS for cycle k arrives or after --cycle-timeout; commands act "
               "from the next period (one sample delay); missing commands as in --realtime");
  app.add_option("--cycle-timeout", o.cycle_timeout_s,
                 with_range("sync frames: wall-clock seconds to wait for the STATUS closing a "
                            "cycle (a lost frame costs this much wall time, not plant time)",
                            lim::kCycleTimeout))
      ->capture_default_str();
  app.add_option("--time-scale", o.time_scale,
                 with_range("realtime: wall-clock seconds per simulated second (1: real time; 5: "
                            "a 1 kHz plant steps every 5 ms of wall time, for hosts that cannot "
                            "hold 1 kHz, such as the TCG VM; the firmware then runs at --rate / "
                            "time-scale)",
                            lim::kTimeScale))
      ->capture_default_str();
  app.add_option("--csv", o.csv_path,
                 "signals CSV output (written as PATH.partial, renamed when the run succeeds)");
  app.add_option("--summary", o.summary_path,
                 "scenario summary JSON output (\"status\": \"ok\", or \"failed\" with the "
                 "reason)");
  app.add_option("--command-timeout", o.command_timeout_s,
                 with_range("lockstep: wait for COMMAND(k)", lim::kCommandTimeout))
      ->capture_default_str();
  app.add_option("--wait-firmware", o.wait_firmware_s,
                 with_range("wait this long for the firmware's boot-up STATUS frame before step 0 "
                            "(0: don't)",
                            lim::kWaitFirmware))
      ->capture_default_str();
  app.add_option("--ref-amplitude", o.ref_amplitude,
                 with_range("y_r amplitude", lim::kRefAmplitude))
      ->capture_default_str();
  app.add_option("--ref-omega", o.ref_omega,
                 with_range("y_r frequency (and below pi x --rate)", lim::kOmega))
      ->capture_default_str();
  app.add_option("--disturbance", o.disturbance_text,
                 "F_L = offset + amplitude sin(omega t): amplitude,omega,offset (N, rad/s, N); "
                 "amplitude " +
                     imptrack::sil::range_text(lim::kForce) + ", omega " +
                     imptrack::sil::range_text(lim::kOmega) + ", offset " +
                     imptrack::sil::range_text(lim::kForceOffset))
      ->capture_default_str();
  app.add_option("--u-limit", o.u_limit, with_range("valve input range of the plant", lim::kULimit))
      ->capture_default_str();
  app.add_option("--noise-seed", o.noise_seed, "sensor noise seed")->capture_default_str();
  app.add_option("--noise-position", o.noise_position,
                 with_range("sensor noise std", lim::kNoisePosition));
  app.add_option("--noise-velocity", o.noise_velocity,
                 with_range("sensor noise std", lim::kNoiseVelocity));
  app.add_option("--noise-pressure", o.noise_pressure,
                 with_range("sensor noise std", lim::kNoisePressure));
  app.add_option("--pressure-offset", o.pressure_offset,
                 with_range("sensor model: the load pressure's zero error (the two chamber "
                            "transducers' offsets, as P_L sees them), added to every sample",
                            lim::kPressureOffset));
  app.add_option("--position-resolution", o.position_resolution,
                 with_range("sensor model: the position sensor's resolution; the measured "
                            "position is rounded to a multiple of it (0: the SENSOR signal's "
                            "LSB only)",
                            lim::kPositionResolution));
  app.add_option("--sensor-set", o.sensor_set,
                 "the SENSOR layout sent (the plant's own when not given): "
                 "hydraulic_position_pressure leaves the velocity off the bus (its DBC: "
                 "firmware/protocol/imptrack_hydraulic_position_pressure.dbc)");
  app.add_option("--on-command-loss", o.on_command_loss,
                 "realtime, sync frames: reaction when no valid COMMAND arrived for "
                 "--command-loss-periods: hold the last command, or zero (the valve's "
                 "spring-centred null)")
      ->check(CLI::IsMember({"hold", "zero"}))
      ->capture_default_str();
  app.add_option("--command-loss-periods", o.command_loss_periods,
                 with_range("realtime, sync frames: periods without a valid COMMAND before the "
                            "reaction",
                            lim::kCommandLossPeriods))
      ->capture_default_str();
  app.add_option("--substeps", o.substeps,
                 with_range("realtime: exact sub-steps per period; a command acts from the next "
                            "sub-step boundary after its arrival (resolution T / substeps)",
                            lim::kSubsteps))
      ->capture_default_str();
  app.add_option("--window", o.window_s,
                 with_range("error statistics over the last window (longer than --duration: "
                            "the whole run)",
                            lim::kWindow))
      ->capture_default_str();
  app.add_option("--plant", o.plant,
                 "plant model in every mode: linear (the paper's eqs. 20-24, exact zero-order "
                 "hold) or nonlinear (the electro-hydraulic actuator: spool dynamics, turbulent "
                 "orifice flow, chambers, cavitation, friction, end stops; RK4; "
                 "docs/nonlinear-plant.md)")
      ->check(CLI::IsMember({"linear", "nonlinear"}))
      ->capture_default_str();
  add_nonlinear_options(app, o.nonlinear);
  app.add_flag("--linearize", o.linearize,
               "write the nonlinear model's Jacobian at centre stroke, P_L = 0, spool at null "
               "(spool infinitely fast, Coulomb friction off) in the paper's 3-state form as "
               "{\"A\", \"B\", \"D\", \"q\"} to --json at --q / --scenario, and exit (no bus)");
  app.add_option("--json", o.json_path, "--linearize: the JSON output file");
  app.add_option("--spec", o.spec_path,
                 "a design spec (tools/design/specs/*.toml): simulate its linear plant at --q "
                 "name=value,... (the others nominal) or --scenario nominal | v0..v<2^l-1> of its "
                 "box (exact zero-order hold of plant + the spec's disturbance class), and send "
                 "the reference of its reference class (its exosystem from x0, sampled exactly); "
                 "--rate and --delay default to the spec's target");
  app.add_option("--list", o.list_spec,
                 "print scenarios as NAME=beta,ktp,kf lines and exit: paper | vertices | min | "
                 "nominal | max | v0..v7, comma-separated, or random:N:SEED (N in [1, 1e6], "
                 "uniform over the box, deterministic)");
}

void validate(const Options& o, const CLI::App& app, const imptrack::sil::Checker& ck) {
  using namespace lim;
  ck.interface("--bus", o.bus);
  ck.real("--rate", o.rate_hz, kRate);
  ck.real("--duration", o.duration_s, kDuration);
  if (std::lround(o.duration_s * o.rate_hz) < 1) {
    ck.usage("--duration x --rate must give at least one step, got " +
             imptrack::sil::format_number(o.duration_s * o.rate_hz));
  }
  ck.real("--window", o.window_s, kWindow);
  ck.real("--time-scale", o.time_scale, kTimeScale);
  ck.real("--cycle-timeout", o.cycle_timeout_s, kCycleTimeout);
  ck.real("--command-timeout", o.command_timeout_s, kCommandTimeout);
  ck.real("--wait-firmware", o.wait_firmware_s, kWaitFirmware);
  ck.real("--ref-amplitude", o.ref_amplitude, kRefAmplitude);
  ck.real("--ref-omega", o.ref_omega, kOmega);
  if (o.ref_omega >= std::numbers::pi * o.rate_hz) {
    ck.usage("--ref-omega must be below the Nyquist frequency pi x --rate = " +
             imptrack::sil::format_number(std::numbers::pi * o.rate_hz) + " rad/s, got " +
             imptrack::sil::format_number(o.ref_omega));
  }
  ck.real("--u-limit", o.u_limit, kULimit);
  ck.real("--noise-position", o.noise_position, kNoisePosition);
  ck.real("--noise-velocity", o.noise_velocity, kNoiseVelocity);
  ck.real("--noise-pressure", o.noise_pressure, kNoisePressure);
  ck.real("--pressure-offset", o.pressure_offset, kPressureOffset);
  ck.real("--position-resolution", o.position_resolution, kPositionResolution);
  ck.integer("--substeps", o.substeps, kSubsteps);
  ck.integer("--command-loss-periods", o.command_loss_periods, kCommandLossPeriods);
  if (o.realtime && 1e9 / o.rate_hz * o.time_scale / o.substeps < 1000.0) {
    ck.usage(
        "--realtime: the wall-clock sub-step 1/--rate x --time-scale / --substeps must be at "
        "least 1 us, got " +
        imptrack::sil::format_number(1e9 / o.rate_hz * o.time_scale / o.substeps) + " ns");
  }
  // Options of one mode given in another would be silently ignored: refuse them.
  if (o.sync_frames && o.realtime) ck.usage("--sync-frames and --realtime exclude each other");
  const bool paced = o.sync_frames || o.realtime;
  auto only = [&](const char* opt, bool allowed, const char* mode) {
    if (app.count(opt) > 0 && !allowed)
      ck.usage(std::string(opt) + " applies to " + mode + " only");
  };
  only("--time-scale", o.realtime, "--realtime");
  only("--substeps", o.realtime, "--realtime");
  only("--cycle-timeout", o.sync_frames, "--sync-frames");
  only("--command-timeout", !paced, "lockstep (neither --realtime nor --sync-frames)");
  only("--delay", !paced, "lockstep (neither --realtime nor --sync-frames)");
  only("--on-command-loss", paced, "--realtime and --sync-frames");
  for (const char* opt : kNonlinearOptionNames) {
    only(opt, o.plant == "nonlinear" || o.linearize, "--plant nonlinear and --linearize");
  }
  only("--json", o.linearize, "--linearize");
  if (o.linearize && o.json_path.empty()) ck.usage("--linearize needs --json FILE");
  if (o.linearize && app.count("--plant") > 0) {
    ck.usage("--plant does not apply to --linearize (it linearises the nonlinear model)");
  }
  only("--command-loss-periods", paced, "--realtime and --sync-frames");
  if (!o.spec_path.empty()) {  // the spec gives the plant, the reference and the disturbance
    if (o.plant != "linear") ck.usage("--plant " + o.plant + ": a spec's plant is linear");
    for (const char* opt : {"--ref-amplitude", "--ref-omega", "--disturbance", "--linearize"}) {
      if (app.count(opt) > 0) {
        ck.usage(std::string(opt) + " does not apply with --spec (the spec gives the plant, " +
                 "the reference and the disturbance)");
      }
    }
  }
}

std::vector<double> parse_list(const std::string& text, std::size_t n, const char* what,
                               const imptrack::sil::Checker& ck) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      ck.usage(std::string(what) + ": not a number: '" + item + "'");
    }
    if (!std::isfinite(v.back())) ck.usage(std::string(what) + ": not finite: '" + item + "'");
  }
  if (v.size() != n) {
    ck.usage(std::string(what) + ": expected " + std::to_string(n) + " comma-separated values");
  }
  return v;
}

}  // namespace imptrack::plant
