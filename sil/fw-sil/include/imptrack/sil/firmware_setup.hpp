// How the SIL builds the firmware side: the generated parameters of the chosen arithmetic, the
// controller and the axis, the node's configuration from the SIL options, and the counters as
// the stats JSON. One definition for imptrack-fw-sil (over SocketCAN) and the in-process SIL
// (sil/inprocess, over hal::inprocess), so both run the same node and axis, built the same way,
// and report the same fields.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>

#include <nlohmann/json.hpp>

#include "imptrack/app/axis.hpp"
#include "imptrack/app/node.hpp"
#include "imptrack/params/dc_motor_1khz.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"
#include "imptrack/params/hydraulic_difference_1khz_estimator.hpp"
#include "imptrack/params/hydraulic_observer_1khz.hpp"
#include "imptrack/params/hydraulic_observer_1khz_estimator.hpp"
#include "imptrack/params/hydraulic_step_sine_1khz.hpp"
#include "imptrack/params/hydraulic_two_tone_1khz.hpp"
#include "imptrack/sil/runtime.hpp"

namespace imptrack::sil::firmware {

namespace hp = imptrack::params::hydraulic_1khz;  // the shipped parameter set (the default)

// The compiled-in parameter sets (the design tool's generated headers), selected by name
// (--params). `spec` is the name of the spec each was synthesised from (the `name` of
// tools/design/specs/<spec>.toml, as the header's first lines state it); `layout` the SENSOR
// layout its plant's sensors send (protocol::kSensorLayouts), `limits` the plausibility limits
// in that layout's units, `needs` the SENSOR signals the set's control law reads (full-state
// feedback: all three; an axis whose layout lacks one of them refuses to start,
// app::FaultCode::kSensorLayout), `estimator` the namespace (under imptrack::params) of the
// generated estimator header of a set with the estimator stage (output feedback), null for
// full-state feedback.
struct ParamSet {
  const char* name;
  const char* spec;
  std::size_t n, r;
  double rate_hz;
  int delay;
  const protocol::SensorLayout* layout = &protocol::kHydraulicSensor;
  const app::SensorLimits* limits = &app::kHydraulicLimits;
  protocol::SignalMask needs = protocol::kAllSignals;
  const char* estimator = nullptr;
};

// One entry from a generated header's namespace (its orders, rate and delay) and the plant's
// sensor.
template <std::size_t N, std::size_t R>
constexpr ParamSet param_set(const char* name, const char* spec, double rate_hz, int delay,
                             const protocol::SensorLayout& layout, const app::SensorLimits& limits,
                             protocol::SignalMask needs = protocol::kAllSignals,
                             const char* estimator = nullptr) {
  return {name, spec, N, R, rate_hz, delay, &layout, &limits, needs, estimator};
}

namespace ss_ = params::hydraulic_step_sine_1khz;
namespace tt_ = params::hydraulic_two_tone_1khz;
namespace dm_ = params::dc_motor_1khz;
namespace oc_ = params::hydraulic_observer_1khz;
inline constexpr const char* kDefaultParamSet = "hydraulic_1khz";
// The sets with the estimator stage (output feedback): an estimator feeds the command of the
// delay it was designed for, so a run must have that delay. Both use the observer set's
// controller header (the shipped gains).
inline constexpr const char* kObserverParamSet = "hydraulic_observer_1khz";
inline constexpr const char* kDifferenceParamSet = "hydraulic_difference_1khz";
inline constexpr ParamSet kParamSets[] = {
    param_set<hp::kN, hp::kR>("hydraulic_1khz", "hydraulic", hp::kRateHz, hp::kDelaySamples,
                              protocol::kHydraulicSensor, app::kHydraulicLimits),
    param_set<ss_::kN, ss_::kR>("hydraulic_step_sine_1khz", "hydraulic_step_sine", ss_::kRateHz,
                                ss_::kDelaySamples, protocol::kHydraulicSensor,
                                app::kHydraulicLimits),
    param_set<tt_::kN, tt_::kR>("hydraulic_two_tone_1khz", "hydraulic_two_tone", tt_::kRateHz,
                                tt_::kDelaySamples, protocol::kHydraulicSensor,
                                app::kHydraulicLimits),
    param_set<dm_::kN, dm_::kR>("dc_motor_1khz", "dc_motor", dm_::kRateHz, dm_::kDelaySamples,
                                protocol::kDcMotorSensor, app::kDcMotorLimits),
    // the shipped gains with position and load pressure only: the velocity from the observer
    param_set<oc_::kN, oc_::kR>(
        kObserverParamSet, "hydraulic_observer", oc_::kRateHz, oc_::kDelaySamples,
        protocol::kHydraulicPositionPressureSensor, app::kHydraulicLimits,
        protocol::signal_bit(0) | protocol::signal_bit(2), "hydraulic_observer_1khz_estimator"),
    // the same with the velocity from the hand-written filtered difference of x_p (100 Hz)
    param_set<oc_::kN, oc_::kR>(
        kDifferenceParamSet, "hydraulic_observer", oc_::kRateHz, oc_::kDelaySamples,
        protocol::kHydraulicPositionPressureSensor, app::kHydraulicLimits,
        protocol::signal_bit(0) | protocol::signal_bit(2), "hydraulic_difference_1khz_estimator"),
};

// The axis's supervision for the set: its sensor layout, limits and needed signals.
constexpr app::SupervisorConfig supervisor_config(const ParamSet& p) {
  return app::supervisor_config(*p.layout, *p.limits, p.needs);
}

// The set on a bus whose SENSOR frames have `layout` (a run's sensor set, of the set's plant:
// imptrack/sil/sensor_set.hpp): the axis decodes that layout, and refuses to start when it lacks
// a signal the set needs.
constexpr ParamSet on_sensor_set(ParamSet p, const protocol::SensorLayout& layout) {
  p.layout = &layout;
  return p;
}

// The set called `name`, or null.
inline const ParamSet* find_param_set(std::string_view name) {
  for (const ParamSet& p : kParamSets) {
    if (name == p.name) return &p;
  }
  return nullptr;
}

// Whether the set's axis has the estimator stage.
inline bool uses_estimator(const ParamSet& p) { return p.estimator != nullptr; }

// "hydraulic_1khz, hydraulic_step_sine_1khz, ..." (for an unknown name's error).
inline std::string param_set_names() {
  std::string s;
  for (const ParamSet& p : kParamSets) s += (s.empty() ? "" : ", ") + std::string(p.name);
  return s;
}

// One line per set: NAME n=N r=R rate=HZ delay=D spec=SPEC layout=LAYOUT, and estimator=NS for
// a set with the estimator stage (--list-params).
inline std::string param_set_table() {
  std::string s;
  for (const ParamSet& p : kParamSets) {
    char line[320];
    std::snprintf(line, sizeof line, "%s n=%zu r=%zu rate=%g delay=%d spec=%s layout=%s%s%s\n",
                  p.name, p.n, p.r, p.rate_hz, p.delay, p.spec, p.layout->name,
                  p.estimator ? " estimator=" : "", p.estimator ? p.estimator : "");
    s += line;
  }
  return s;
}

// The node's part of imptrack-fw-sil's options (defaults as there).
struct NodeOptions {
  bool realtime = false;
  std::string sync = "sensor";  // sensor | timer | frame
  double timeout_periods = 1.5;
  double sync_timeout_s = 0.5;
  double rate_hz = hp::kRateHz;
  double idle_timeout_s = 30.0;
  double duration_s = 0.0;  // realtime: stop after this long (0: until signalled)
  int status_every = 100;   // cycles per STATUS heartbeat (10 Hz at 1 kHz)
};

// The options as the firmware's run-time configuration (checked by the caller before).
inline app::NodeConfig node_config(const NodeOptions& opt) {
  using app::NodeMode;
  app::NodeConfig cfg;
  cfg.mode = opt.sync == "frame"   ? NodeMode::kSyncFrame
             : !opt.realtime       ? NodeMode::kLockstep
             : opt.sync == "timer" ? NodeMode::kTimer
                                   : NodeMode::kSensorSync;
  cfg.period_ns = static_cast<std::int64_t>(1e9 / opt.rate_hz + 0.5);
  cfg.sensor_timeout_ns =
      static_cast<std::int64_t>(opt.timeout_periods * static_cast<double>(cfg.period_ns));
  cfg.sync_timeout_ns = static_cast<std::int64_t>(opt.sync_timeout_s * 1e9);
  cfg.idle_timeout_ns = static_cast<std::int64_t>(opt.idle_timeout_s * 1e9);
  cfg.duration_ns = opt.duration_s > 0 ? static_cast<std::int64_t>(opt.duration_s * 1e9) : 0;
  cfg.status_every = static_cast<std::uint32_t>(opt.status_every);
  cfg.max_wait_ns = 100'000'000;  // 100 ms: SIGTERM/SIGINT seen within that
  return cfg;
}

namespace detail {
// One generated header's parameters in the arithmetic `arith`.
template <const auto& Dbl, const auto& Flt, const auto& Fix, const auto& FixScaling, class Fn>
decltype(auto) with_arith(const std::string& arith, Fn&& fn) {
  const auto identity = std::remove_cvref_t<decltype(FixScaling)>::identity();
  if (arith == "double") return fn(Dbl, identity);
  if (arith == "float") return fn(Flt, identity);
  return fn(Fix, FixScaling);
}
}  // namespace detail

// Calls fn(params, scaling) with the generated parameters of the set `set` (kParamSets; checked
// by the caller, anything else is the default) in the arithmetic `arith` (double | float |
// fixed; checked by the caller): the floating-point types on unscaled signals, fixed point on
// the generated per-channel scaling. fn is called with ControllerParams<V, C, 3, R> of the
// set's R, or ObserverParams for a set with the estimator stage, so it must be generic (AxisFor,
// make_controller and make_axis take either); it returns the same type for every set.
// A set with the estimator stage (output feedback): the controller's parameters, the estimator's
// (the observer header's, in the same arithmetic), its measured SENSOR channels and the command
// delay it was designed for.
template <typename Value, typename Coef, std::size_t R, typename ECoef, std::size_t P,
          std::size_t M>
struct ObserverParams {
  const ControllerParams<Value, Coef, 3, R>& ctrl;
  const EstimatorParams<ECoef, 3, P, M>& est;
  const std::size_t (&measured)[P];
  int delay;
};

// The axis type of a set's parameters (full state, or with the estimator stage).
template <class Params>
struct AxisOf;
template <typename Value, typename Coef, std::size_t R>
struct AxisOf<ControllerParams<Value, Coef, 3, R>> {
  using type = app::Axis<Value, Coef, R>;
};
template <typename Value, typename Coef, std::size_t R, typename ECoef, std::size_t P,
          std::size_t M>
struct AxisOf<ObserverParams<Value, Coef, R, ECoef, P, M>> {
  using type = app::Axis<Value, Coef, R, StateEstimator<Value, ECoef, 3, P, M>>;
};
template <class Params>
using AxisFor = typename AxisOf<std::remove_cvref_t<Params>>::type;

namespace detail {
template <const auto& Dbl, const auto& Flt, const auto& Fix, const auto& FixScaling,
          const auto& EDbl, const auto& EFlt, const auto& EFix, const auto& Measured, int Delay,
          class Fn>
decltype(auto) with_observer_arith(const std::string& arith, Fn&& fn) {
  const auto identity = std::remove_cvref_t<decltype(FixScaling)>::identity();
  auto bundle = [](const auto& c, const auto& e) { return ObserverParams{c, e, Measured, Delay}; };
  if (arith == "double") return fn(bundle(Dbl, EDbl), identity);
  if (arith == "float") return fn(bundle(Flt, EFlt), identity);
  return fn(bundle(Fix, EFix), FixScaling);
}
}  // namespace detail

template <class Fn>
decltype(auto) with_params(const std::string& set, const std::string& arith, Fn&& fn) {
  namespace ss = params::hydraulic_step_sine_1khz;
  namespace tt = params::hydraulic_two_tone_1khz;
  namespace dm = params::dc_motor_1khz;
  namespace oc = params::hydraulic_observer_1khz;
  namespace ob = params::hydraulic_observer_1khz_estimator;
  namespace df = params::hydraulic_difference_1khz_estimator;
  static_assert(ob::kDelaySamples == oc::kDelaySamples && ob::kRateHz == oc::kRateHz);
  static_assert(df::kDelaySamples == oc::kDelaySamples && df::kRateHz == oc::kRateHz);
  if (set == kObserverParamSet) {
    return detail::with_observer_arith<oc::kDouble, oc::kFloat, oc::kFixed, oc::kFixedScaling,
                                       ob::kDouble, ob::kFloat, ob::kFixed, ob::kMeasured,
                                       ob::kDelaySamples>(arith, fn);
  }
  if (set == kDifferenceParamSet) {
    return detail::with_observer_arith<oc::kDouble, oc::kFloat, oc::kFixed, oc::kFixedScaling,
                                       df::kDouble, df::kFloat, df::kFixed, df::kMeasured,
                                       df::kDelaySamples>(arith, fn);
  }
  if (set == "hydraulic_step_sine_1khz") {
    return detail::with_arith<ss::kDouble, ss::kFloat, ss::kFixed, ss::kFixedScaling>(arith, fn);
  }
  if (set == "hydraulic_two_tone_1khz") {
    return detail::with_arith<tt::kDouble, tt::kFloat, tt::kFixed, tt::kFixedScaling>(arith, fn);
  }
  if (set == "dc_motor_1khz") {
    return detail::with_arith<dm::kDouble, dm::kFloat, dm::kFixed, dm::kFixedScaling>(arith, fn);
  }
  return detail::with_arith<hp::kDouble, hp::kFloat, hp::kFixed, hp::kFixedScaling>(arith, fn);
}
template <class Fn>
decltype(auto) with_params(const std::string& arith, Fn&& fn) {
  return with_params(kDefaultParamSet, arith, std::forward<Fn>(fn));
}

// The controller of `params` (validated by Controller::create) into `ctrl`; the axis is then
// AxisT(ctrl, AxisT::make_gains(scaling, layout), scaling, cfg), as make_axis does, with the
// sensor layout and supervision of the set (supervisor_config).
template <typename Value, typename Coef, std::size_t R>
ParamCheck make_controller(const ControllerParams<Value, Coef, 3, R>& params,
                           typename app::Axis<Value, Coef, R>::Ctrl& ctrl) {
  return app::Axis<Value, Coef, R>::Ctrl::create(params, ctrl);
}
template <typename Value, typename Coef, std::size_t R>
app::Axis<Value, Coef, R> make_axis(const typename app::Axis<Value, Coef, R>::Ctrl& ctrl,
                                    const Scaling<3, R>& scaling,
                                    const app::SupervisorConfig& cfg = {}) {
  using AxisT = app::Axis<Value, Coef, R>;
  return AxisT(ctrl, AxisT::make_gains(scaling, *cfg.sensor_layout), scaling, cfg);
}
// Either kind of set: make_controller validates the controller's (and the estimator's)
// parameters; make_axis(ctrl, params, scaling) is then the set's axis.
template <typename Value, typename Coef, std::size_t R, typename ECoef, std::size_t P,
          std::size_t M>
ParamCheck make_controller(const ObserverParams<Value, Coef, R, ECoef, P, M>& params,
                           typename app::Axis<Value, Coef, R>::Ctrl& ctrl) {
  StateEstimator<Value, ECoef, 3, P, M> est;
  if (const ParamCheck st = decltype(est)::create(params.est, est); st != ParamCheck::kOk)
    return st;
  return app::Axis<Value, Coef, R>::Ctrl::create(params.ctrl, ctrl);
}
template <typename Value, typename Coef, std::size_t R>
app::Axis<Value, Coef, R> make_axis(const typename app::Axis<Value, Coef, R>::Ctrl& ctrl,
                                    const ControllerParams<Value, Coef, 3, R>&,
                                    const Scaling<3, R>& scaling,
                                    const app::SupervisorConfig& cfg) {
  return make_axis<Value, Coef, R>(ctrl, scaling, cfg);
}
template <typename Value, typename Coef, std::size_t R, typename ECoef, std::size_t P,
          std::size_t M>
AxisFor<ObserverParams<Value, Coef, R, ECoef, P, M>> make_axis(
    const typename app::Axis<Value, Coef, R>::Ctrl& ctrl,
    const ObserverParams<Value, Coef, R, ECoef, P, M>& params, const Scaling<3, R>& scaling,
    const app::SupervisorConfig& cfg) {
  using AxisT = AxisFor<ObserverParams<Value, Coef, R, ECoef, P, M>>;
  typename AxisT::Estimator est;
  (void)AxisT::Estimator::create(params.est, est);  // validated by make_controller
  return AxisT(ctrl, AxisT::make_gains(scaling, *cfg.sensor_layout), scaling, est, params.measured,
               params.delay, cfg);
}

// What a run of the node reports (imptrack-fw-sil --stats).
struct StatsInput {
  std::string arith;
  std::string mode;  // lockstep | realtime | sync-frame
  std::string sync;  // sensor | timer | frame
  app::NodeCounters node;
  app::AxisCounters axis;
  int final_state = 0;
  int fault_code = 0;
  std::uint64_t kernel_drops = 0;
  std::uint64_t tx_retries = 0;
  RealtimeReport realtime;
};

inline nlohmann::json stats_json(const StatsInput& s) {
  const auto& n = s.node;
  const auto& c = s.axis;
  return {{"arith", s.arith},
          {"mode", s.mode},
          {"sync", s.sync},
          {"sync_errors", n.sync_errors},
          {"sync_losses", n.sync_losses},
          {"cycles", n.cycles},
          {"cycles_without_sensor", n.cycles_without_sensor},
          {"sensor_ok", c.sensor_ok},
          {"reference_ok", c.reference_ok},
          {"commands", c.commands},
          {"crc_errors", c.crc_errors},
          {"wrong_length", c.wrong_length},
          {"foreign_ids", c.foreign_ids},
          {"reference_stale", c.reference_stale},
          {"sensor_lost", c.sensor_lost},
          {"sensor_repeated", c.sensor_repeated},
          {"no_new_data", c.no_new_data},
          {"implausible", c.implausible},
          {"safe_state_entries", c.safe_state_entries},
          {"recoveries", c.recoveries},
          {"final_state", s.final_state},
          {"fault_code", s.fault_code},
          {"overruns", n.overruns},
          {"saturated_steps", c.saturated},
          {"send_errors", n.send_errors},
          {"rx_errors", n.rx_errors},
          {"error_frames", n.error_frames},
          {"kernel_drops", s.kernel_drops},
          {"tx_retries", s.tx_retries},
          {"realtime", to_json(s.realtime)}};
}

}  // namespace imptrack::sil::firmware
