// imptrack-plant: the hydraulic actuator as a bus node (sensor node + reference supervisor).
//
// Each control cycle k it sends REFERENCE(k) (y_r, the supervisor role) and SENSOR(k) (the
// measured state), then applies the valve command: the paper's model (docs/conventions.md)
// at the chosen q, with the load disturbance, integrated exactly between samples (zero-order
// hold of the command; matrix exponential of plant + disturbance generator; model/plant.hpp).
//
//   lockstep (default): the plant advances only when COMMAND(k) has arrived (matched by its
//     SensorCounter). --delay 0: COMMAND(k) acts over [kT, (k+1)T); --delay 1: over
//     [(k+1)T, (k+2)T). Deterministic: the CSV depends on nothing but the inputs.
//   realtime: cycles on CLOCK_MONOTONIC absolute deadlines; a command is applied when it
//     arrives, to within 1/substeps of a period (--substeps exact sub-steps per period, 10 by
//     default).
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "imptrack/hal/clock.hpp"
#include "imptrack/hal/socketcan.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/plant.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/sil/cli.hpp"
#include "imptrack/sil/runtime.hpp"

namespace {

namespace hal = imptrack::hal;
namespace model = imptrack::model;
namespace proto = imptrack::protocol;

struct Options {
  std::string bus = "vcan0";
  std::string scenario = "nominal";
  std::string q_text;  // "beta,ktp,kf"
  std::string name;
  double rate_hz = 1000.0;
  double duration_s = 60.0;
  int delay = 1;
  bool realtime = false;
  double time_scale = 1.0;  // realtime: wall-clock seconds per simulated second
  bool sync_frames = false;  // paced by the firmware's STATUS after a SYNC frame
  double cycle_timeout_s = 0.05;
  std::string csv_path;
  std::string summary_path;
  double command_timeout_s = 5.0;
  double wait_firmware_s = 10.0;
  double ref_amplitude = 0.02, ref_omega = 0.2;
  std::string disturbance_text = "1000,0.2,0";
  double u_limit = 10.0;
  std::uint64_t noise_seed = 0;
  double noise_position = 0.0, noise_velocity = 0.0, noise_pressure = 0.0;
  double window_s = 10.0;
  int substeps = 10;
  std::string on_command_loss = "zero";  // realtime: hold | zero
  int command_loss_periods = 5;
};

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

bool send(hal::SocketCanPort& port, std::uint32_t id, const proto::Payload& p) {
  return imptrack::sil::send_payload(port, id, p);
}

struct Stats {
  long steps = 0;
  long sensor_frames = 0;
  long command_frames = 0;       // valid COMMAND frames received
  long commands_matched = 0;     // answered the SENSOR of this cycle
  long commands_unmatched = 0;   // valid but for another cycle (late or duplicated)
  long command_bad = 0;          // CRC or length errors
  long foreign_frames = 0;
  long timeouts = 0;             // lockstep: COMMAND(k) missing after the timeout
  long send_failures = 0;
  long fault_resets = 0;         // supervisor role: EnableRequest pulses after a firmware fault
  long command_loss_events = 0;  // realtime: reactions to missing commands
  long fw_fault_commands = 0;    // COMMAND frames reporting the Fault state
  long cycle_timeouts = 0;       // sync frames: no STATUS closing the cycle within the timeout
  long status_bad = 0;           // sync frames: STATUS frames failing length or CRC
  double max_abs_error_window = 0.0, sum_sq_window = 0.0;
  long n_window = 0;
  double peak_abs_u = 0.0;
};

// Allowed ranges: one table for --help and for the checks.
namespace lim {
using imptrack::sil::Range;
constexpr Range kRate{1.0, 1e5, "Hz"};
constexpr Range kDuration{1e-3, 1e6, "s"};
constexpr Range kTimeScale{0.01, 1000.0, ""};
constexpr Range kCycleTimeout{1e-3, 10.0, "s"};
constexpr Range kCommandTimeout{1e-3, 3600.0, "s"};
constexpr Range kWaitFirmware{0.0, 3600.0, "s"};
constexpr Range kRefAmplitude{0.0, 0.2, "m"};  // SENSOR's position range is +-0.2097 m
constexpr Range kOmega{0.0, 1000.0, "rad/s"};
constexpr Range kForce{0.0, 1e5, "N"};
constexpr Range kForceOffset{-1e5, 1e5, "N"};
constexpr Range kULimit{1e-3, 16.38, "V"};  // COMMAND's ValveVoltage range is +-16.384 V
constexpr Range kNoisePosition{0.0, 0.2, "m"};  // beyond a signal's range noise is meaningless
constexpr Range kNoiseVelocity{0.0, 0.8, "m/s"};
constexpr Range kNoisePressure{0.0, 1.6e7, "Pa"};
constexpr Range kWindow{0.0, 1e6, "s"};
constexpr Range kSubsteps{1, 100, ""};
constexpr Range kCommandLossPeriods{1, 1e6, ""};
constexpr Range kListCount{1, 1e6, "scenarios"};
// Explicit q: up to ten times outside the box of Table 2 (beyond, the model is not the paper's
// actuator any more and its exponential over a period can overflow).
constexpr double kQFactor = 10.0;
}  // namespace lim

// Every option checked before anything is opened; exits 2 with one line on the first bad one.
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
  ck.integer("--substeps", o.substeps, kSubsteps);
  ck.integer("--command-loss-periods", o.command_loss_periods, kCommandLossPeriods);
  if (o.realtime && 1e9 / o.rate_hz * o.time_scale / o.substeps < 1000.0) {
    ck.usage("--realtime: the wall-clock sub-step 1/--rate x --time-scale / --substeps must be at "
             "least 1 us, got " +
             imptrack::sil::format_number(1e9 / o.rate_hz * o.time_scale / o.substeps) + " ns");
  }
  // Options of one mode given in another would be silently ignored: refuse them.
  if (o.sync_frames && o.realtime) ck.usage("--sync-frames and --realtime exclude each other");
  const bool paced = o.sync_frames || o.realtime;
  auto only = [&](const char* opt, bool allowed, const char* mode) {
    if (app.count(opt) > 0 && !allowed) ck.usage(std::string(opt) + " applies to " + mode + " only");
  };
  only("--time-scale", o.realtime, "--realtime");
  only("--substeps", o.realtime, "--realtime");
  only("--cycle-timeout", o.sync_frames, "--sync-frames");
  only("--command-timeout", !paced, "lockstep (neither --realtime nor --sync-frames)");
  only("--delay", !paced, "lockstep (neither --realtime nor --sync-frames)");
  only("--on-command-loss", paced, "--realtime and --sync-frames");
  only("--command-loss-periods", paced, "--realtime and --sync-frames");
}

// --list random:N:SEED, strictly: N in [1, 1e6], SEED an unsigned 64-bit integer.
void parse_random_list(const std::string& spec, unsigned long long& n, unsigned long long& seed,
                       const imptrack::sil::Checker& ck) {
  const std::string body = spec.substr(7);
  const auto colon = body.find(':');
  const std::string what = "--list random:N:SEED (N an integer in " +
                           imptrack::sil::range_text(lim::kListCount) +
                           ", SEED an unsigned integer)";
  if (colon == std::string::npos ||
      !imptrack::sil::parse_unsigned(body.substr(0, colon), n) ||
      !imptrack::sil::parse_unsigned(body.substr(colon + 1), seed)) {
    ck.usage(what + ", got '" + spec + "'");
  }
  if (static_cast<double>(n) < lim::kListCount.lo || static_cast<double>(n) > lim::kListCount.hi) {
    ck.usage(what + ", got N = " + body.substr(0, colon));
  }
}

int run(int argc, char** argv) {
  using imptrack::sil::with_range;
  const imptrack::sil::Checker ck("imptrack-plant");
  Options o;
  imptrack::sil::LaunchOptions launch;
  CLI::App app{"imptrack plant node: hydraulic actuator model on a CAN bus"};
  app.add_option("--bus", o.bus, "CAN interface")->capture_default_str();
  app.add_option("--scenario", o.scenario, "min | nominal | max | v0..v7 (box vertices)")
      ->capture_default_str();
  app.add_option("--q", o.q_text,
                 "explicit q: beta,ktp,kf (overrides --scenario); each within ten times the box "
                 "of Table 2 (outside the box: a warning)");
  app.add_option("--name", o.name, "scenario name in outputs (default: the scenario)");
  app.add_option("--rate", o.rate_hz, with_range("control rate", lim::kRate))->capture_default_str();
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
  app.add_option("--ref-amplitude", o.ref_amplitude, with_range("y_r amplitude", lim::kRefAmplitude))
      ->capture_default_str();
  app.add_option("--ref-omega", o.ref_omega,
                 with_range("y_r frequency (and below pi x --rate)", lim::kOmega))
      ->capture_default_str();
  app.add_option("--disturbance", o.disturbance_text,
                 "F_L = offset + amplitude sin(omega t): amplitude,omega,offset (N, rad/s, N); "
                 "amplitude " + imptrack::sil::range_text(lim::kForce) + ", omega " +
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
  std::string list_spec;
  app.add_option("--list", list_spec,
                 "print scenarios as NAME=beta,ktp,kf lines and exit: paper | vertices | min | "
                 "nominal | max | v0..v7, comma-separated, or random:N:SEED (N in [1, 1e6], "
                 "uniform over the box, deterministic)");
  launch.add_to(app);
  ck.parse(app, argc, argv);

  if (!list_spec.empty()) {
    std::vector<model::Scenario> list;
    if (list_spec.rfind("random:", 0) == 0) {
      unsigned long long n = 0, seed = 0;
      parse_random_list(list_spec, n, seed, ck);
      std::mt19937_64 gen(seed);
      const model::QBox box;
      // Uniform draws from the 53-bit mantissa: identical on every platform (std::*_distribution
      // is implementation-defined).
      auto u01 = [&] { return static_cast<double>(gen() >> 11) * 0x1.0p-53; };
      list.reserve(n);
      for (unsigned long long i = 0; i < n; ++i) {
        const double a = u01(), b = u01(), c = u01();
        list.push_back({"r" + std::to_string(i),
                        {box.lo.beta + a * (box.hi.beta - box.lo.beta),
                         box.lo.ktp + b * (box.hi.ktp - box.lo.ktp),
                         box.lo.kf + c * (box.hi.kf - box.lo.kf)}});
      }
    } else {
      std::stringstream names(list_spec);  // a comma-separated list of sets
      std::string one;
      while (std::getline(names, one, ',')) {
        const auto part = model::named_scenarios(one);
        if (part.empty()) ck.usage("--list: unknown scenario set: '" + one + "'");
        list.insert(list.end(), part.begin(), part.end());
      }
    }
    for (const auto& sc : list) {
      std::printf("%s=%.17g,%.17g,%.17g\n", sc.name.c_str(), sc.q.beta, sc.q.ktp, sc.q.kf);
    }
    return std::fflush(stdout) == 0 && !std::ferror(stdout) ? 0 : 1;
  }

  validate(o, app, ck);
  launch.check(ck);
  model::Q q{};
  if (!o.q_text.empty()) {
    const auto v = parse_list(o.q_text, 3, "--q", ck);
    q = {v[0], v[1], v[2]};
    const model::QBox box;
    const double f = lim::kQFactor;
    ck.real("--q beta", q.beta, {box.lo.beta / f, box.hi.beta * f, "Pa"});
    ck.real("--q ktp", q.ktp, {0.0, box.hi.ktp * f, "m^3/(s Pa)"});
    ck.real("--q kf", q.kf, {box.lo.kf / f, box.hi.kf * f, ""});
    if (o.name.empty()) o.name = "custom";
  } else {
    const auto s = model::named_scenarios(o.scenario);
    if (s.size() != 1) ck.usage("--scenario: unknown or not a single scenario: '" + o.scenario + "'");
    q = s[0].q;
    if (o.name.empty()) o.name = s[0].name;
  }
  const auto dv = parse_list(o.disturbance_text, 3, "--disturbance", ck);
  ck.real("--disturbance amplitude", dv[0], lim::kForce);
  ck.real("--disturbance omega", dv[1], lim::kOmega);
  ck.real("--disturbance offset", dv[2], lim::kForceOffset);
  const model::SineDisturbance dist{dv[0], dv[1], dv[2]};
  if (!model::QBox{}.contains(q)) {
    std::fprintf(stderr, "imptrack-plant: warning: q = (%g, %g, %g) is outside the box of Table 2\n",
                 q.beta, q.ktp, q.kf);
  }

  // Outputs next: an unwritable path is bad input, found before the bus is touched.
  imptrack::sil::OutputFile csv, summary;
  std::string err;
  if (!o.csv_path.empty() && !csv.open(o.csv_path, err)) ck.usage("--csv: " + err);
  if (!o.summary_path.empty() && !summary.open(o.summary_path, err)) {
    csv.discard();  // usage() exits without running destructors
    ck.usage("--summary: " + err);
  }

  const model::StateSpace ss = model::hydraulic_model(q);
  const double t_s = 1.0 / o.rate_hz;
  const int sub = o.realtime ? o.substeps : 1;
  model::DiscretePlant plant(ss.a, ss.b, ss.d, ss.c, t_s / sub, dist);

  const imptrack::sil::RealtimeReport realtime = launch.apply_realtime("imptrack-plant");
  hal::SocketCanPort port;
  if (!imptrack::sil::open_can_port(port, imptrack::sil::can_config(o.bus.c_str()),
                                    "imptrack-plant")) {
    return imptrack::sil::kExitBus;
  }

  if (csv.is_open()) {
    std::fprintf(csv.get(), "k,t_s,y_r_m,x_p_m,v_p_mps,p_l_pa,f_l_n,u_cmd_v,u_applied_v,e_m\n");
  }

  std::mt19937_64 rng(o.noise_seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const long steps = std::lround(o.duration_s * o.rate_hz);
  const long window_start = steps - std::lround(o.window_s * o.rate_hz);
  Stats st;
  double u_applied = 0.0;  // held command acting now
  double u_next = 0.0;     // delay 1: the command that acts from the next step
  std::uint8_t counter = 0;
  // Supervisor role: after the firmware reports a fault, pulse EnableRequest low for one cycle
  // (a fault reset, rising edge) every kResetEvery cycles until it runs again.
  constexpr long kResetEvery = 50;
  int fw_state = -1;
  long since_reset = kResetEvery;
  long periods_without_command = 0;

  // Wall-clock length of a sub-step: the simulated one stretched by --time-scale.
  const std::int64_t sub_ns = static_cast<std::int64_t>(t_s * o.time_scale / sub * 1e9 + 0.5);
  const std::int64_t period_ns_rt = sub_ns * sub;
  std::int64_t grid_t0 = 0, grid_k = 0, grid_overruns = 0;

  auto decode_command = [&](const hal::CanFrame& f, proto::CommandMsg& c) {
    if (f.error) return false;
    if (f.id != proto::CommandMsg::kId) {
      ++st.foreign_frames;
      return false;
    }
    if (proto::decode(f.data.data(), f.len, c) != proto::DecodeError::kOk) {
      ++st.command_bad;
      return false;
    }
    ++st.command_frames;
    fw_state = static_cast<int>(c.state);
    if (c.state == proto::ControllerState::kFault) ++st.fw_fault_commands;
    return true;
  };
  auto clamp_u = [&](double u) { return std::fmax(-o.u_limit, std::fmin(o.u_limit, u)); };
  // Paced modes: a valid COMMAND received in this period (matched or not to SENSOR(k)) becomes
  // the command to apply, clamped to the valve's input range.
  auto accept_command = [&](const proto::CommandMsg& c, std::uint8_t k_counter) {
    if (c.sensor_counter == k_counter) {
      ++st.commands_matched;
    } else {
      ++st.commands_unmatched;
    }
    return clamp_u(proto::CommandMsg::kValveVoltage.to_physical(c.valve_voltage));
  };
  // Paced modes: a period without a valid COMMAND counts; after --command-loss-periods the
  // configured reaction (zero: the valve's spring-centred null; hold: keep the last command).
  auto command_loss_check = [&](long k, double u_cmd) {
    if (!std::isnan(u_cmd)) {
      periods_without_command = 0;
      return;
    }
    if (++periods_without_command != o.command_loss_periods) return;
    ++st.command_loss_events;
    std::fprintf(stderr, "imptrack-plant: step %ld: no valid COMMAND for %d periods: %s\n", k,
                 o.command_loss_periods,
                 o.on_command_loss == "zero" ? "valve to 0 V" : "holding the last command");
    if (o.on_command_loss == "zero") u_applied = 0.0;
  };

  launch.signal_ready("imptrack-plant");  // port open: the loop (first the firmware's boot-up) starts
  std::string failure;  // why the run failed (empty: it did not)
  if (o.wait_firmware_s > 0) {
    // The firmware announces itself with a STATUS frame when its port is open (like a CANopen
    // boot-up message); starting before that would lose SENSOR(0).
    const std::int64_t deadline =
        hal::monotonic_ns() + static_cast<std::int64_t>(o.wait_firmware_s * 1e9);
    bool up = false;
    while (!up) {
      hal::CanFrame f;
      hal::RxInfo info;
      const hal::Status rs = port.receive_until(f, info, deadline);
      if (rs.code == hal::Errc::kTimeout) break;
      if (rs.ok() && !f.error && f.id == proto::StatusMsg::kId) up = true;
    }
    if (!up) {
      char why[160];
      std::snprintf(why, sizeof why, "no STATUS frame from the firmware on %s within %.1f s",
                    o.bus.c_str(), o.wait_firmware_s);
      failure = why;
    }
  }

  for (long k = 0; failure.empty() && k < steps; ++k) {
    const double t = static_cast<double>(k) * t_s;
    const double yr = o.ref_amplitude * std::sin(o.ref_omega * t);
    const Eigen::VectorXd& x = plant.x();

    proto::ReferenceMsg ref;
    ref.counter = counter;
    ref.position_ref = proto::ReferenceMsg::kPositionRef.to_raw(yr);
    bool pulse = false;
    if (fw_state == static_cast<int>(proto::ControllerState::kFault) && since_reset >= kResetEvery) {
      pulse = true;
      since_reset = 0;
      ++st.fault_resets;
      std::fprintf(stderr, "imptrack-plant: step %ld: firmware reports a fault; fault reset\n", k);
    }
    ++since_reset;
    ref.enable_request = !pulse;
    proto::SensorMsg sen;
    sen.counter = counter;
    sen.position = proto::SensorMsg::kPosition.to_raw(x(0) + o.noise_position * gauss(rng));
    sen.velocity = proto::SensorMsg::kVelocity.to_raw(x(1) + o.noise_velocity * gauss(rng));
    sen.pressure = proto::SensorMsg::kPressure.to_raw(x(2) + o.noise_pressure * gauss(rng));
    proto::Payload p{};
    proto::encode(ref, p);
    if (!send(port, proto::ReferenceMsg::kId, p)) ++st.send_failures;
    proto::encode(sen, p);
    if (!send(port, proto::SensorMsg::kId, p)) ++st.send_failures;
    ++st.sensor_frames;

    const double e = x(0) - yr;
    if (k >= window_start) {
      st.max_abs_error_window = std::fmax(st.max_abs_error_window, std::fabs(e));
      st.sum_sq_window += e * e;
      ++st.n_window;
    }
    double u_cmd = std::nan("");

    if (o.sync_frames) {
      proto::SyncMsg y;
      y.counter = counter;
      proto::encode(y, p);
      if (!send(port, proto::SyncMsg::kId, p)) ++st.send_failures;
      // The period ends with the firmware's STATUS for this cycle (or the timeout); the newest
      // COMMAND received meanwhile acts over the next period.
      const std::int64_t deadline =
          hal::monotonic_ns() + static_cast<std::int64_t>(o.cycle_timeout_s * 1e9);
      for (;;) {
        hal::CanFrame f;
        hal::RxInfo info;
        const hal::Status rs = port.receive_until(f, info, deadline);
        if (rs.code == hal::Errc::kTimeout) {
          ++st.cycle_timeouts;
          break;
        }
        if (!rs.ok() || f.error) continue;
        if (f.id == proto::StatusMsg::kId) {
          proto::StatusMsg sm;
          if (proto::decode(f.data.data(), f.len, sm) != proto::DecodeError::kOk) {
            ++st.status_bad;
            continue;
          }
          fw_state = static_cast<int>(sm.state);
          if (sm.cycle_counter == counter) break;
          continue;  // a late STATUS of an earlier cycle
        }
        proto::CommandMsg c;
        if (!decode_command(f, c)) continue;
        u_cmd = accept_command(c, counter);
      }
      if (csv.is_open()) {
        std::fprintf(csv.get(), "%ld,%.6f,%.9e,%.9e,%.9e,%.9e,%.9e,%.6f,%.6f,%.9e\n", k, t, yr,
                     x(0), x(1), x(2), plant.disturbance(), u_cmd, u_applied, e);
      }
      plant.step(u_applied);
      st.peak_abs_u = std::fmax(st.peak_abs_u, std::fabs(u_applied));
      if (!std::isnan(u_cmd)) u_applied = u_cmd;  // acts over the next period
      command_loss_check(k, u_cmd);
    } else if (!o.realtime) {
      // Wait for COMMAND(k); anything else is counted and skipped.
      const std::int64_t deadline =
          hal::monotonic_ns() + static_cast<std::int64_t>(o.command_timeout_s * 1e9);
      bool got = false;
      while (!got) {
        hal::CanFrame f;
        hal::RxInfo info;
        const hal::Status rs = port.receive_until(f, info, deadline);
        if (rs.code == hal::Errc::kTimeout) break;
        if (!rs.ok()) continue;
        proto::CommandMsg c;
        if (!decode_command(f, c)) continue;
        if (c.sensor_counter != counter) {
          ++st.commands_unmatched;
          continue;
        }
        ++st.commands_matched;
        u_cmd = clamp_u(proto::CommandMsg::kValveVoltage.to_physical(c.valve_voltage));
        got = true;
      }
      if (!got) {
        ++st.timeouts;
        char why[160];
        std::snprintf(why, sizeof why, "COMMAND for step %ld not received within %.1f s", k,
                      o.command_timeout_s);
        failure = why;
        break;
      }
      if (o.delay == 0) {
        u_applied = u_cmd;
      } else {
        u_applied = u_next;
        u_next = u_cmd;
      }
      if (csv.is_open()) {
        std::fprintf(csv.get(), "%ld,%.6f,%.9e,%.9e,%.9e,%.9e,%.9e,%.6f,%.6f,%.9e\n", k, t, yr,
                     x(0), x(1), x(2), plant.disturbance(), u_cmd, u_applied, e);
      }
      st.peak_abs_u = std::fmax(st.peak_abs_u, std::fabs(u_applied));
      plant.step(u_applied);
    } else {
      // Integrate this period in sub-steps; commands take effect at the next sub-step boundary
      // after their arrival.
      // Periods on an absolute CLOCK_MONOTONIC grid t0 + k T: the sub-step boundaries are
      // deadlines on that grid (receive_until sleeps until each), so the last boundary of a
      // period is the start of the next and the rate does not drift with the work done. A
      // period that starts more than one period late re-anchors the grid (counted). t0 is half
      // a period after the firmware's STATUS frame, so SENSOR frames arrive mid-way between two
      // firmware cycles.
      if (k == 0) grid_t0 = hal::monotonic_ns() + period_ns_rt / 2;
      std::int64_t period_start = grid_t0 + grid_k * period_ns_rt;
      // Late periods catch up (their sub-step deadlines have passed, so they run back to
      // back): the mean rate stays the control rate. Only a stall of more than kMaxCatchUp
      // periods re-anchors the grid and loses those periods (counted in grid_overruns).
      constexpr std::int64_t kMaxCatchUp = 50;
      if (const std::int64_t late = hal::monotonic_ns() - period_start;
          late > kMaxCatchUp * period_ns_rt) {
        grid_t0 += (late / period_ns_rt) * period_ns_rt;
        period_start = grid_t0 + grid_k * period_ns_rt;
        ++grid_overruns;
      }
      ++grid_k;
      if (csv.is_open()) {
        std::fprintf(csv.get(), "%ld,%.6f,%.9e,%.9e,%.9e,%.9e,%.9e,%s,%.6f,%.9e\n", k, t, yr, x(0),
                     x(1), x(2), plant.disturbance(), "nan", u_applied, e);
      }
      for (int j = 0; j < sub; ++j) {
        const std::int64_t boundary = period_start + (j + 1) * sub_ns;
        for (;;) {
          hal::CanFrame f;
          hal::RxInfo info;
          const hal::Status rs = port.receive_until(f, info, boundary);
          if (!rs.ok()) break;  // timeout: this sub-step's boundary reached
          proto::CommandMsg c;
          if (!decode_command(f, c)) continue;
          u_cmd = accept_command(c, counter);
        }
        plant.step(u_applied);  // the command held over this sub-step
        st.peak_abs_u = std::fmax(st.peak_abs_u, std::fabs(u_applied));
        if (!std::isnan(u_cmd)) u_applied = u_cmd;
      }
      command_loss_check(k, u_cmd);
    }
    ++st.steps;
    counter = static_cast<std::uint8_t>((counter + 1) % proto::kCounterModulo);
  }

  const double rms = st.n_window > 0 ? std::sqrt(st.sum_sq_window / static_cast<double>(st.n_window)) : 0.0;
  nlohmann::json j = {
      {"name", o.name},
      {"q", {{"beta", q.beta}, {"ktp", q.ktp}, {"kf", q.kf}}},
      {"mode", o.sync_frames ? "sync-frames" : o.realtime ? "realtime" : "lockstep"},
      {"rate_hz", o.rate_hz},
      {"time_scale", o.realtime ? o.time_scale : 0.0},
      {"delay_samples", o.realtime ? -1 : o.delay},
      {"steps", st.steps},
      {"steps_requested", steps},
      {"max_abs_error_m_last_10s", st.max_abs_error_window},
      {"rms_error_m_last_10s", rms},
      {"peak_abs_voltage_v", st.peak_abs_u},
      {"sensor_frames", st.sensor_frames},
      {"command_frames", st.command_frames},
      {"commands_matched", st.commands_matched},
      {"commands_unmatched", st.commands_unmatched},
      {"command_bad_frames", st.command_bad},
      {"foreign_frames", st.foreign_frames},
      {"command_timeouts", st.timeouts},
      {"cycle_timeouts", st.cycle_timeouts},
      {"status_bad_frames", st.status_bad},
      {"send_failures", st.send_failures},
      {"fault_resets", st.fault_resets},
      {"command_loss_events", st.command_loss_events},
      {"fw_fault_commands", st.fw_fault_commands},
      {"kernel_drops", port.stats().rx_kernel_drops},
      {"grid_overruns", grid_overruns},
      {"realtime", imptrack::sil::to_json(realtime)}};
  if (failure.empty() && st.steps != steps) failure = "ran " + std::to_string(st.steps) + " of " + std::to_string(steps) + " steps";
  j["status"] = failure.empty() ? "ok" : "failed";
  if (!failure.empty()) j["reason"] = failure;
  int rc = failure.empty() ? imptrack::sil::kExitOk : imptrack::sil::kExitRunFailed;
  if (!failure.empty()) std::fprintf(stderr, "imptrack-plant: run failed: %s\n", failure.c_str());
  // All or nothing: the CSV of a failed run is removed; the summary says "failed" and why.
  if (csv.is_open()) {
    if (!failure.empty()) {
      csv.discard();
    } else if (!csv.commit(err)) {
      std::fprintf(stderr, "imptrack-plant: --csv: %s\n", err.c_str());
      rc = imptrack::sil::kExitRunFailed;
    }
  }
  if (summary.is_open() && !imptrack::sil::write_and_commit(summary, j.dump(2) + "\n", err)) {
    std::fprintf(stderr, "imptrack-plant: --summary: %s\n", err.c_str());
    rc = imptrack::sil::kExitRunFailed;
  }
  std::fprintf(stderr, "imptrack-plant: %s: %ld steps, max|e| last %.0f s = %.3e m, peak |u| = %.3f V\n",
               o.name.c_str(), st.steps, o.window_s, st.max_abs_error_window, st.peak_abs_u);
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {  // a bug, not bad input: every input is checked first
    std::fprintf(stderr, "imptrack-plant: internal error: %s\n", e.what());
    return imptrack::sil::kExitRunFailed;
  }
}
