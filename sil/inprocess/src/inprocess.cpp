// The in-process SIL runner (imptrack/sil/inprocess.hpp).
#include "imptrack/sil/inprocess.hpp"

#include <cmath>
#include <cstdio>
#include <memory>

#include "imptrack/hal/inprocess_can.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/sil/firmware_setup.hpp"
#include "imptrack/sil/param_spec.hpp"
#include "imptrack/sil/sensor_set.hpp"
#include "options.hpp"  // sil/plant: the option ranges (lim)
#include "outputs.hpp"
#include "spec_plant.hpp"  // sil/plant: a design spec's plant and reference

namespace imptrack::sil::inprocess {

namespace {

namespace hal = imptrack::hal;
namespace fw = imptrack::sil::firmware;
using Bus = hal::inprocess::Bus;
using Port = hal::inprocess::Port;

// The ranges of imptrack-plant's options (sil/plant/options.hpp), and the lockstep's own.
bool in(double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; }
std::string range(const char* field, double lo, double hi, const char* unit) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%s: must be a finite number in [%g, %g]%s%s", field, lo, hi,
                *unit ? " " : "", unit);
  return buf;
}

// The SENSOR layout on the bus: the settings' sensor set, else the parameter set's (check() has
// made sure both exist and carry the plant's states).
const protocol::SensorLayout* bus_sensor_set(const Settings& s) {
  if (s.sensor_set.empty()) return fw::find_param_set(s.params)->layout;
  return protocol::find_sensor_layout_named(s.sensor_set.c_str());
}

plant::LoopConfig loop_config(const Settings& s, const char* interface) {
  plant::LoopConfig cfg;
  cfg.mode = plant::Mode::kLockstep;
  cfg.bus = interface;
  cfg.rate_hz = s.rate_hz;
  cfg.steps = std::lround(s.duration_s * s.rate_hz);
  cfg.window_start = cfg.steps - std::lround(s.window_s * s.rate_hz);
  cfg.delay = s.delay;
  cfg.ref_amplitude = s.ref_amplitude;
  cfg.ref_omega = s.ref_omega;
  // A spec's plant takes the spec's input range (its target.u_limit), as imptrack-plant does.
  cfg.u_limit = s.spec != nullptr ? s.spec->u_limit : s.u_limit;
  cfg.noise_seed = s.noise_seed;
  cfg.sensors.noise_position = s.noise_position;
  cfg.sensors.noise_velocity = s.noise_velocity;
  cfg.sensors.noise_pressure = s.noise_pressure;
  cfg.sensors.pressure_offset = s.pressure_offset;
  cfg.sensors.position_resolution = s.position_resolution;
  cfg.sensor_layout = bus_sensor_set(s);
  // Simulated time does not pass while the plant waits (the pump answers at once or never):
  // the timeouts only bound a wait that cannot happen here.
  return cfg;
}

// params: ControllerParams, or fw::ObserverParams for a set with the estimator stage.
template <class Params, std::size_t R>
Result run_scenario(const Scenario& sc, const Settings& s, const Outputs& o, const Params& params,
                    const Scaling<3, R>& scaling) {
  using AxisT = fw::AxisFor<Params>;
  using NodeT = app::Node<AxisT, Port, hal::inprocess::SimClock>;
  Result r;
  const plant::LoopConfig cfg = loop_config(s, o.interface);
  r.steps_requested = cfg.steps;

  typename AxisT::Ctrl ctrl;
  if (const auto st = fw::make_controller(params, ctrl); st != ParamCheck::kOk) {
    r.failure = std::string("firmware parameters rejected: ") + to_string(st);
    return r;
  }
  const fw::ParamSet& set = *fw::find_param_set(s.params);  // checked
  AxisT axis = fw::make_axis(ctrl, params, scaling,
                             fw::supervisor_config(fw::on_sensor_set(set, *cfg.sensor_layout)));

  Bus bus(o.interface);
  bus.reset_time_ns(o.log_t0_ns - bus.frame_spacing_ns());  // the boot-up STATUS at log_t0_ns
  bus.set_log(o.candump_log);
  const hal::CanConfig can = can_config(o.interface);  // as the vcan programs open theirs
  Port fw_port, plant_port;
  if (!fw_port.open(bus, can).ok() || !plant_port.open(bus, can).ok()) {
    r.failure = "in-process bus: cannot open the ports";
    return r;
  }
  hal::inprocess::SimClock clock(bus);
  fw::NodeOptions nopt;
  nopt.status_every = s.status_every;
  NodeT node(axis, fw_port, clock, fw::node_config(nopt));
  // The plant's blocking receive on an empty queue lets the node handle what it was sent.
  plant_port.set_pump({[](void* n) { (void)static_cast<NodeT*>(n)->drain(); }, &node});

  plant::PlantSpec spec;  // the plant imptrack-plant builds from the same choice
  spec.model = s.plant_model;
  spec.q = sc.q;
  spec.disturbance = sc.disturbance;
  spec.period_s = 1.0 / s.rate_hz;
  spec.nonlinear = s.nonlinear;
  std::unique_ptr<model::DiscreteExosystem> reference;
  if (s.spec != nullptr) {
    spec.spec = s.spec;
    spec.spec_q = sc.spec_q;
    reference = std::make_unique<model::DiscreteExosystem>(plant::reference_exosystem(*s.spec),
                                                           1.0 / s.rate_hz);
  }
  const std::unique_ptr<model::ActuatorPlant> actuator = plant::make_plant(spec);
  if (o.csv != nullptr) plant::write_csv_header(o.csv, *cfg.sensor_layout);
  plant::PlantLoop<Port> loop(cfg, plant_port, *actuator, o.csv, reference.get());

  node.start();  // the boot-up STATUS the plant waits for
  if (loop.wait_firmware()) {
    const auto period_ns = static_cast<std::int64_t>(1e9 / s.rate_hz + 0.5);
    for (long k = 0; k < cfg.steps; ++k) {
      bus.set_time_ns(o.log_t0_ns + (k + 1) * period_ns);
      if (!loop.step(k)) break;
    }
    if (loop.result().failure.empty()) loop.in_physical_range();  // after the last step
  }
  r.plant = loop.result();
  r.failure = r.plant.failure;
  if (r.failure.empty() && r.plant.stats.steps != cfg.steps) {
    r.failure = "ran " + std::to_string(r.plant.stats.steps) + " of " + std::to_string(cfg.steps) +
                " steps";
  }
  if (bus.log_failed()) r.failure = "candump log: write failed";
  r.firmware.node = node.counters();
  r.firmware.axis = axis.counters();
  r.firmware.final_state = static_cast<int>(axis.state());
  r.firmware.fault_code = static_cast<int>(axis.fault());
  r.firmware.kernel_drops = fw_port.stats().rx_kernel_drops;
  r.plant_kernel_drops = plant_port.stats().rx_kernel_drops;
  r.frames = bus.frames();
  r.end_time_ns = bus.time_ns();
  if (const model::ActuatorExtremes* x = actuator->extremes(); x != nullptr) {
    r.has_extremes = true;
    r.extremes = *x;
  }
  return r;
}

}  // namespace

std::string check(const Settings& s) {
  namespace lim = plant::lim;
  const fw::ParamSet* set = fw::find_param_set(s.params);
  if (set == nullptr) {
    return "params: unknown parameter set '" + s.params + "'; known: " + fw::param_set_names();
  }
  if (s.spec == nullptr && !protocol::same_states(*set->layout, protocol::kHydraulicSensor)) {
    return "params: the set '" + s.params + "' is for the SENSOR layout '" + set->layout->name +
           "' (spec '" + set->spec + "'): it runs with that spec only";
  }
  if (s.spec != nullptr) {
    if (std::string why = plant::spec_sensor_problem(*s.spec); !why.empty()) {
      return "spec: " + why;
    }
    if (std::string why = fw::spec_mismatch(*set, *s.spec); !why.empty()) return "spec: " + why;
    if (s.plant_model != plant::PlantModel::kLinear) {
      return "plant_model: a spec's plant is linear (the nonlinear plant is the paper's)";
    }
  }
  if (s.rate_hz != set->rate_hz) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "rate_hz: must be %g Hz, the rate of the firmware's generated parameters",
                  set->rate_hz);
    return buf;
  }
  if (!in(s.duration_s, lim::kDuration.lo, lim::kDuration.hi)) {
    return range("duration_s", lim::kDuration.lo, lim::kDuration.hi, "s");
  }
  if (std::lround(s.duration_s * s.rate_hz) < 1) return "duration_s: shorter than one period";
  if (!in(s.window_s, lim::kWindow.lo, lim::kWindow.hi)) {  // longer than the run: all of it
    return range("window_s", lim::kWindow.lo, lim::kWindow.hi, "s");
  }
  if (s.delay != 0 && s.delay != 1) return "delay: must be 0 or 1";
  if (fw::uses_estimator(*set) && s.delay != set->delay) {
    return "delay: must be " + std::to_string(set->delay) + " with parameter set '" + s.params +
           "' (its estimator is designed for that command delay)";
  }
  if (s.arith != "double" && s.arith != "float" && s.arith != "fixed") {
    return "arith: must be double, float or fixed";
  }
  if (!in(s.ref_amplitude, lim::kRefAmplitude.lo, lim::kRefAmplitude.hi)) {
    return range("ref_amplitude", lim::kRefAmplitude.lo, lim::kRefAmplitude.hi, "m");
  }
  if (!in(s.ref_omega, lim::kOmega.lo, lim::kOmega.hi)) {
    return range("ref_omega", lim::kOmega.lo, lim::kOmega.hi, "rad/s");
  }
  if (!in(s.u_limit, lim::kULimit.lo, lim::kULimit.hi)) {
    return range("u_limit", lim::kULimit.lo, lim::kULimit.hi, "V");
  }
  if (!in(s.noise_position, lim::kNoisePosition.lo, lim::kNoisePosition.hi)) {
    return range("noise_position", lim::kNoisePosition.lo, lim::kNoisePosition.hi, "m");
  }
  if (!in(s.noise_velocity, lim::kNoiseVelocity.lo, lim::kNoiseVelocity.hi)) {
    return range("noise_velocity", lim::kNoiseVelocity.lo, lim::kNoiseVelocity.hi, "m/s");
  }
  if (!in(s.noise_pressure, lim::kNoisePressure.lo, lim::kNoisePressure.hi)) {
    return range("noise_pressure", lim::kNoisePressure.lo, lim::kNoisePressure.hi, "Pa");
  }
  if (!in(s.pressure_offset, lim::kPressureOffset.lo, lim::kPressureOffset.hi)) {
    return range("pressure_offset", lim::kPressureOffset.lo, lim::kPressureOffset.hi, "Pa");
  }
  if (!in(s.position_resolution, lim::kPositionResolution.lo, lim::kPositionResolution.hi)) {
    return range("position_resolution", lim::kPositionResolution.lo, lim::kPositionResolution.hi,
                 "m");
  }
  if (!s.sensor_set.empty()) {
    std::string why;
    if (choose_sensor_set(s.sensor_set, *set->layout, why) == nullptr) {
      return "sensor_set: " + why;
    }
  }
  if (s.status_every < 0 || s.status_every > 1000000) {
    return "status_every: must be an integer in [0, 1000000] cycles";
  }
  return {};
}

std::string sensor_set_refusal(const Settings& s) {
  const fw::ParamSet& set = *fw::find_param_set(s.params);
  const protocol::SensorLayout& bus = *bus_sensor_set(s);
  const protocol::SignalMask missing = bus.missing(set.needs);
  std::string names;
  for (std::size_t i = 0; i < protocol::kSensorStates; ++i) {
    if ((missing & protocol::signal_bit(i)) != 0)
      names += (names.empty() ? "" : ", ") + std::string(bus.x[i].state);
  }
  if (names.empty()) return {};
  return "parameters '" + s.params + "' need " + names + ", which the sensor set '" + bus.name +
         "' does not provide: the firmware refuses to start (fault 0x6330)";
}

Result run(const Scenario& scenario, const Settings& settings, const Outputs& outputs) {
  if (std::string why = check(settings); !why.empty()) {
    Result r;
    r.failure = "settings: " + why;
    return r;
  }
  const auto& q = scenario.q;
  const auto& d = scenario.disturbance;
  if (!std::isfinite(q.beta) || !std::isfinite(q.ktp) || !std::isfinite(q.kf) || !(q.beta > 0) ||
      q.ktp < 0 || !(q.kf > 0) || !std::isfinite(d.amplitude) || !std::isfinite(d.omega) ||
      !std::isfinite(d.offset)) {
    Result r;
    r.failure = "scenario " + scenario.name + ": q or disturbance not finite / not positive";
    return r;
  }
  if (settings.spec != nullptr) {
    if (std::string why = plant::check_spec_q(*settings.spec, scenario.spec_q); !why.empty()) {
      Result r;
      r.failure = "scenario " + scenario.name + ": " + why;
      return r;
    }
  }
  if (settings.plant_model == plant::PlantModel::kNonlinear) {
    std::string why = model::check_physical(settings.nonlinear, q);
    if (why.empty()) why = model::check_integration(settings.nonlinear, q, 1.0 / settings.rate_hz);
    if (!why.empty()) {
      Result r;
      r.failure = "scenario " + scenario.name + ": nonlinear plant: " + why;
      return r;
    }
  }
  return fw::with_params(settings.params, settings.arith,
                         [&](const auto& params, const auto& scaling) {
                           return run_scenario(scenario, settings, outputs, params, scaling);
                         });
}

nlohmann::json plant_summary_json(const Scenario& scenario, const Settings& s, const Result& r) {
  const plant::RunInfo info{
      scenario.name,
      s.spec != nullptr ? plant::hydraulic_q(*s.spec, scenario.spec_q) : scenario.q,
      "lockstep",
      s.rate_hz,
      0.0,
      s.delay,
      r.steps_requested,
      plant::plant_model_name(s.plant_model),
      r.has_extremes ? &r.extremes : nullptr,
      r.has_extremes ? &s.nonlinear : nullptr,
      bus_sensor_set(s),
      {s.noise_position, s.noise_velocity, s.noise_pressure, s.pressure_offset,
       s.position_resolution}};
  nlohmann::json j = plant::summary_json(info, r.plant.stats, r.plant_kernel_drops,
                                         r.plant.grid_overruns, RealtimeReport{}, r.failure);
  j["bus"] = "inprocess";
  if (s.spec != nullptr) j["spec"] = plant::spec_json(*s.spec, {scenario.name, scenario.spec_q});
  if (s.spec != nullptr || s.params != fw::kDefaultParamSet) j["params"] = s.params;
  return j;
}

nlohmann::json firmware_stats_json(const Settings& s, const Result& r) {
  fw::StatsInput in;
  in.arith = s.arith;
  in.mode = "lockstep";
  in.sync = "sensor";
  in.node = r.firmware.node;
  in.axis = r.firmware.axis;
  in.final_state = r.firmware.final_state;
  in.fault_code = r.firmware.fault_code;
  in.kernel_drops = r.firmware.kernel_drops;
  in.tx_retries = 0;  // the in-process bus never refuses a frame
  return fw::stats_json(in);
}

}  // namespace imptrack::sil::inprocess
