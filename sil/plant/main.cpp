// imptrack-plant: the hydraulic actuator as a bus node (sensor node + reference supervisor).
//
// Each control cycle k it sends REFERENCE(k) (y_r, the supervisor role) and SENSOR(k) (the
// measured state), then applies the valve command: the paper's model (docs/conventions.md)
// at the chosen q, with the load disturbance, integrated exactly between samples (zero-order
// hold of the command; matrix exponential of plant + disturbance generator; model/plant.hpp),
// or with --plant nonlinear the electro-hydraulic actuator of which it is the linearisation
// (model/nonlinear_actuator.hpp, docs/nonlinear-plant.md), both built by plant_model.hpp behind
// the model::ActuatorPlant interface. --linearize writes the nonlinear model's Jacobian.
// --spec FILE runs a design spec's linear plant at a q of its box instead, with its disturbance
// class and its reference class (spec_plant.hpp).
//
// The parts: options.{hpp,cpp} (the command line and its checks), scenarios.{hpp,cpp} (names
// and --list to q), loop.hpp (the cycle and the modes lockstep, realtime and sync frames, generic
// over the CAN port), outputs.{hpp,cpp} (CSV, summary JSON). This file wires them: options,
// outputs opened, the plant built, the SocketCAN port opened, the loop run, the outputs written.
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "imptrack/hal/socketcan.hpp"
#include "imptrack/model/actuator.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/nonlinear_actuator.hpp"
#include "imptrack/sil/cli.hpp"
#include "imptrack/sil/runtime.hpp"
#include "imptrack/sil/sensor_set.hpp"
#include "loop.hpp"
#include "options.hpp"
#include "outputs.hpp"
#include "plant_model.hpp"
#include "scenarios.hpp"
#include "spec_plant.hpp"

namespace {

namespace hal = imptrack::hal;
namespace model = imptrack::model;
namespace plant = imptrack::plant;

// --linearize: the nonlinear model's Jacobian at the operating point in the paper's 3-state
// form, {"A": [[...]], "B": [...], "D": [...], "q": [beta, ktp, kf]}; no bus.
int write_linearisation(const plant::Options& o, const model::Q& q,
                        const model::ElectroHydraulicParams& p, const imptrack::sil::Checker& ck) {
  const model::Linearisation l = model::linearise(q, p);
  nlohmann::json a = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) a.push_back({l.a(i, 0), l.a(i, 1), l.a(i, 2)});
  const nlohmann::json j = {{"A", a},
                            {"B", {l.b(0), l.b(1), l.b(2)}},
                            {"D", {l.d(0), l.d(1), l.d(2)}},
                            {"q", {q.beta, q.ktp, q.kf}}};
  imptrack::sil::OutputFile out;
  std::string err;
  if (!out.open(o.json_path, err)) ck.usage("--json: " + err);
  if (!imptrack::sil::write_and_commit(out, j.dump(2) + "\n", err)) {
    std::fprintf(stderr, "imptrack-plant: --json: %s\n", err.c_str());
    return imptrack::sil::kExitRunFailed;
  }
  return imptrack::sil::kExitOk;
}

int run(int argc, char** argv) {
  const imptrack::sil::Checker ck("imptrack-plant");
  plant::Options o;
  imptrack::sil::LaunchOptions launch;
  CLI::App app{"imptrack plant node: hydraulic actuator model on a CAN bus"};
  plant::add_options(app, o);
  launch.add_to(app);
  ck.parse(app, argc, argv);

  if (!o.list_spec.empty() && !o.spec_path.empty()) {
    ck.usage("--list prints the paper's scenarios: not with --spec (its points are nominal, v0..)");
  }
  if (!o.list_spec.empty()) {
    for (const auto& sc : plant::list_scenarios(o.list_spec, ck)) {
      std::printf("%s=%.17g,%.17g,%.17g\n", sc.name.c_str(), sc.q.beta, sc.q.ktp, sc.q.kf);
    }
    return std::fflush(stdout) == 0 && !std::ferror(stdout) ? 0 : 1;
  }

  // --spec: the spec read first, so --rate and --delay default to its target.
  imptrack::design::Spec dspec;
  plant::SpecPoint point;
  const bool with_spec = !o.spec_path.empty();
  if (with_spec) {
    try {
      dspec = imptrack::design::load_spec(o.spec_path);
    } catch (const std::exception& e) {
      ck.usage("--spec '" + o.spec_path + "': " + e.what());
    }
    if (const std::string why = plant::spec_sensor_problem(dspec); !why.empty()) {
      ck.usage("--spec: " + why);
    }
    if (app.count("--rate") == 0) o.rate_hz = dspec.rate_hz;
    if (app.count("--delay") == 0) o.delay = dspec.delay;
    if (app.count("--u-limit") == 0) o.u_limit = dspec.u_limit;  // the plant's input range
  }
  plant::validate(o, app, ck);
  launch.check(ck);
  if (with_spec) {
    if (!o.q_text.empty()) {
      if (const std::string why = plant::parse_spec_q(dspec, o.q_text, point.q); !why.empty()) {
        ck.usage(why);
      }
      point.name = "custom";
    } else if (!plant::spec_named_point(dspec, o.scenario, point)) {
      ck.usage("--scenario '" + o.scenario + "': with --spec, nominal or v0..v" +
               std::to_string((std::size_t{1} << dspec.l()) - 1));
    }
    if (o.name.empty()) o.name = point.name;
    point.name = o.name;
  }
  const model::Q q = with_spec ? plant::hydraulic_q(dspec, point.q) : plant::run_q(o, ck);
  const auto dv = plant::parse_list(o.disturbance_text, 3, "--disturbance", ck);
  ck.real("--disturbance amplitude", dv[0], plant::lim::kForce);
  ck.real("--disturbance omega", dv[1], plant::lim::kOmega);
  ck.real("--disturbance offset", dv[2], plant::lim::kForceOffset);
  const model::SineDisturbance dist{dv[0], dv[1], dv[2]};
  if (!with_spec && !model::QBox{}.contains(q)) {
    std::fprintf(stderr,
                 "imptrack-plant: warning: q = (%g, %g, %g) is outside the box of Table 2\n",
                 q.beta, q.ktp, q.kf);
  }

  plant::PlantSpec spec;
  spec.q = q;
  spec.disturbance = dist;
  (void)plant::parse_plant_model(o.plant, spec.model);  // checked by validate()
  // Checked where the nonlinear model is used: integrated at the plant step (the realtime
  // sub-step), or only linearised.
  if (o.plant == "nonlinear" || o.linearize) {
    const double step_s = o.linearize ? 0.0 : 1.0 / o.rate_hz / (o.realtime ? o.substeps : 1);
    spec.nonlinear = plant::nonlinear_params(o.nonlinear, q, step_s, ck);
  }
  if (o.linearize) return write_linearisation(o, q, spec.nonlinear, ck);

  // The SENSOR layout sent: the plant's own (the spec's plant.states: checked above), or another
  // sensor set of the same states.
  const imptrack::protocol::SensorLayout* sensor_set =
      with_spec ? plant::spec_sensor_layout(dspec) : &imptrack::protocol::kHydraulicSensor;
  if (!o.sensor_set.empty()) {
    std::string why;
    sensor_set = imptrack::sil::choose_sensor_set(o.sensor_set, *sensor_set, why);
    if (sensor_set == nullptr) ck.usage("--sensor-set " + why);
  }

  // Outputs next: an unwritable path is bad input, found before the bus is touched.
  imptrack::sil::OutputFile csv, summary;
  std::string err;
  if (!o.csv_path.empty() && !csv.open(o.csv_path, err)) ck.usage("--csv: " + err);
  if (!o.summary_path.empty() && !summary.open(o.summary_path, err)) {
    csv.discard();  // usage() exits without running destructors
    ck.usage("--summary: " + err);
  }

  plant::LoopConfig cfg;
  cfg.mode = o.sync_frames ? plant::Mode::kSyncFrames
             : o.realtime  ? plant::Mode::kRealtime
                           : plant::Mode::kLockstep;
  cfg.bus = o.bus;
  cfg.rate_hz = o.rate_hz;
  cfg.steps = std::lround(o.duration_s * o.rate_hz);
  cfg.window_start = cfg.steps - std::lround(o.window_s * o.rate_hz);
  cfg.delay = o.delay;
  cfg.time_scale = o.time_scale;
  cfg.substeps = o.realtime ? o.substeps : 1;
  cfg.cycle_timeout_s = o.cycle_timeout_s;
  cfg.command_timeout_s = o.command_timeout_s;
  cfg.wait_firmware_s = o.wait_firmware_s;
  cfg.ref_amplitude = o.ref_amplitude;
  cfg.ref_omega = o.ref_omega;
  cfg.u_limit = o.u_limit;
  cfg.noise_seed = o.noise_seed;
  cfg.sensors.noise_position = o.noise_position;
  cfg.sensors.noise_velocity = o.noise_velocity;
  cfg.sensors.noise_pressure = o.noise_pressure;
  cfg.sensors.pressure_offset = o.pressure_offset;
  cfg.sensors.position_resolution = o.position_resolution;
  cfg.zero_on_command_loss = o.on_command_loss == "zero";
  cfg.command_loss_periods = o.command_loss_periods;
  cfg.sensor_layout = sensor_set;

  spec.period_s = 1.0 / o.rate_hz / cfg.substeps;
  if (with_spec) {
    spec.spec = &dspec;
    spec.spec_q = point.q;
  }
  const std::unique_ptr<model::ActuatorPlant> actuator = plant::make_plant(spec);
  std::unique_ptr<model::DiscreteExosystem> reference;
  if (with_spec) {
    reference = std::make_unique<model::DiscreteExosystem>(plant::reference_exosystem(dspec),
                                                           1.0 / o.rate_hz);
  }

  const imptrack::sil::RealtimeReport realtime = launch.apply_realtime("imptrack-plant");
  hal::SocketCanPort port;
  if (!imptrack::sil::open_can_port(port, imptrack::sil::can_config(o.bus.c_str()),
                                    "imptrack-plant")) {
    return imptrack::sil::kExitBus;
  }
  port.set_receive_batch(hal::SocketCanPort::kMaxRxBatch);  // it waits through receive() only
  if (csv.is_open()) plant::write_csv_header(csv.get(), *cfg.sensor_layout);

  plant::PlantLoop<hal::SocketCanPort> loop(cfg, port, *actuator,
                                            csv.is_open() ? csv.get() : nullptr, reference.get());
  launch.signal_ready(
      "imptrack-plant");  // port open: the loop (first the firmware's boot-up) starts
  plant::LoopResult res = loop.run();

  const plant::Stats& st = res.stats;
  std::string& failure = res.failure;
  if (failure.empty() && st.steps != cfg.steps) {
    failure = "ran " + std::to_string(st.steps) + " of " + std::to_string(cfg.steps) + " steps";
  }
  const plant::RunInfo info{o.name,
                            q,
                            o.sync_frames ? "sync-frames"
                            : o.realtime  ? "realtime"
                                          : "lockstep",
                            o.rate_hz,
                            o.realtime ? o.time_scale : 0.0,
                            o.realtime ? -1 : o.delay,
                            cfg.steps,
                            actuator->model_name(),
                            actuator->extremes(),
                            actuator->extremes() != nullptr ? &spec.nonlinear : nullptr,
                            cfg.sensor_layout,
                            cfg.sensors};
  nlohmann::json j = plant::summary_json(info, st, port.stats().rx_kernel_drops, res.grid_overruns,
                                         realtime, failure);
  if (with_spec) j["spec"] = plant::spec_json(dspec, point);
  if (!failure.empty()) std::fprintf(stderr, "imptrack-plant: run failed: %s\n", failure.c_str());
  const int rc = plant::commit_outputs(csv, summary, j, !failure.empty());
  std::fprintf(stderr,
               "imptrack-plant: %s: %ld steps, max|e| last %.0f s = %.3e %s, peak |u| = %.3f V\n",
               o.name.c_str(), st.steps, o.window_s, st.max_abs_error_window,
               cfg.sensor_layout->x[0].unit, st.peak_abs_u);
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
