// The hydraulic axis application's control cycle with its supervision, free of OS and bus-driver
// types: it consumes received frames (id + payload) and produces the frames to send. The SIL
// program (sil/fw-sil) wraps it with the SocketCAN port; the MCU images (firmware/targets) with
// their own port.
//
// Two ways to drive it, one cycle logic:
//   event-driven (lockstep SIL, PIL): on_frame() for every frame; a SENSOR frame runs a cycle at
//     once and returns its COMMAND.
//   periodic (real-time): receive() for every frame, then cycle() once per period; a period
//     without a new SENSOR is a NO_NEW_DATA cycle. The period may come from the node's timer,
//     from the SENSOR frame's arrival with a watchdog, or from a SYNC frame (cycle_on_sync();
//     the caller's watchdog reports a lost SYNC master with time_base_lost()).
//
// One cycle is the data path through four stages, each in its own header:
//   1. receive    (receiver.hpp) decode (length, CRC) on arrival, and once per cycle the E2E
//                 check of SENSOR and REFERENCE (imptrack/protocol/e2e.hpp: CRC with data ID,
//                 alive counter, windowed NODATA/INIT/VALID/INVALID state machine). Frames
//                 failing length or CRC are counted and dropped: the controller never sees them.
//   2. check      (plausibility.hpp) a new sensor sample: inside the configured ranges, the
//                 position step since the previous sample below the configured maximum per cycle
//                 (rate of change, scaled by lost samples), and not frozen (all three values
//                 repeating while the valve command applied meanwhile changed by more than a
//                 live plant could absorb without moving an LSB).
//   3. supervise  (supervisor.hpp, the state machine and its transition table; fault reaction in
//                 the manner of CiA 402): running, the controller steps on each new usable
//                 sample; sensor or reference data not VALID for `invalid_cycles_to_safe`
//                 consecutive cycles, or one implausible sample, enters the safe state in that
//                 same cycle: valve command 0 V (the null of a servo valve), internal model
//                 frozen, fault code (EMCY style) in STATUS. Recovery needs
//                 `valid_cycles_to_recover` consecutive valid cycles and then a rising edge of
//                 the REFERENCE frame's EnableRequest (a fault reset); the controller restarts
//                 bumplessly from the 0 V it was holding. The first start needs the same valid
//                 cycles and EnableRequest set (no edge: there is no fault to reset).
//   4. step and encode  the controller (imptrack/controller.hpp) on the new sample, and the
//                 COMMAND that answers it (the null command outside kRunning).
//                 With an estimator (output feedback, Est a StateEstimator: imptrack/estimator.hpp)
//                 the controller acts on the estimate: the measured channels of the sample go
//                 through the estimator (the unmeasured SENSOR fields are not converted or used
//                 by the control path), and the estimator advances with the command the valve
//                 holds over the sample: the previous COMMAND with the one-sample command delay
//                 the estimator was designed for, this one without. Without (FullState, the
//                 default) the cycle is the full-state one, unchanged.
//
// Execution context: the firmware's receive/control task; bounded time, no allocation, integer
// comparisons only in supervision (limits converted to raw bus units at construction).
#pragma once

#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "imptrack/app/config.hpp"
#include "imptrack/app/plausibility.hpp"
#include "imptrack/app/receiver.hpp"
#include "imptrack/app/supervisor.hpp"
#include "imptrack/controller.hpp"
#include "imptrack/estimator.hpp"
#include "imptrack/protocol/e2e.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/scaling.hpp"
#include "imptrack/signal_gain.hpp"

namespace imptrack::app {

// Every state measured: the controller acts on the sample (no estimator stage).
struct FullState {};

namespace detail {
template <class Est>
struct EstimatorStage {
  Est est;
  std::size_t measured[Est::kP];  // SENSOR channels (0 position, 1 velocity, 2 pressure) of y
  int delay = 1;                  // command delay the estimator was designed for (0 | 1)
};
template <>
struct EstimatorStage<FullState> {};
// The estimator's input count (every state for FullState) and whether Est fits an axis of Value.
template <class Est, class Value>
struct EstimatorTraits {
  static constexpr std::size_t kP = Est::kP;
  static constexpr bool kFits = std::is_same_v<typename Est::ValueType, Value> && Est::kN == 3;
};
template <class Value>
struct EstimatorTraits<FullState, Value> {
  static constexpr std::size_t kP = 3;
  static constexpr bool kFits = true;
};
}  // namespace detail

// R: the internal model's order (the reference class of the generated parameters; 2 for the
// shipped one-sine parameters). The cycle does not depend on it. Est: FullState, or the
// estimator stage (a StateEstimator<Value, C, 3, P, M> of any coefficient type C).
template <typename Value, typename Coef, std::size_t R = 2, class Est = FullState>
class Axis {
 public:
  static constexpr std::size_t kN = 3;  // x = [position, velocity, pressure]
  static constexpr std::size_t kR = R;
  static constexpr bool kFullState = std::is_same_v<Est, FullState>;
  using Ctrl = Controller<Value, Coef, kN, kR>;
  using Estimator = Est;
  static constexpr std::size_t kP = detail::EstimatorTraits<Est, Value>::kP;  // measured
  static_assert(detail::EstimatorTraits<Est, Value>::kFits,
                "the estimator estimates the axis's 3 states on its value type (its signals are "
                "the controller's)");

  // Bus raw units to controller units, from the codec's factors and the build's scaling.
  struct Gains {
    RawToValue<Value> x[kN];
    RawToValue<Value> y;  // reference
    ValueToRaw<Value> u;
  };

  // `layout`: the SENSOR layout of the parameter set (the same as SupervisorConfig's).
  static constexpr Gains make_gains(
      const Scaling<kN, kR>& s,
      const protocol::SensorLayout& layout = protocol::kHydraulicSensor) noexcept {
    using protocol::CommandMsg;
    using protocol::ReferenceMsg;
    Gains g{};
    for (std::size_t i = 0; i < kN; ++i) {
      g.x[i] = RawToValue<Value>(layout.x[i].signal.factor / s.x[i]);
    }
    g.y = RawToValue<Value>(ReferenceMsg::kPositionRef.factor / s.y);
    g.u = ValueToRaw<Value>(s.u / CommandMsg::kValveVoltage.factor);
    return g;
  }

  constexpr Axis(const Ctrl& controller, const Gains& gains, const Scaling<kN, kR>& s,
                 const SupervisorConfig& cfg = {}) noexcept
      : ctrl_(controller),
        gains_(gains),
        pos_to_y_(RawToValue<Value>(cfg.sensor_layout->x[0].signal.factor / s.y)),
        sensor_(cfg.e2e, *cfg.sensor_layout),
        reference_(cfg.e2e),
        plausibility_(cfg),
        supervisor_(cfg) {
    ctrl_.reset();
    // A parameter set needing a signal the layout does not provide never runs.
    if (cfg.sensor_layout->missing(cfg.required_signals) != 0) {
      supervisor_.refuse(FaultCode::kSensorLayout);
    }
  }

  // With an estimator: `measured[j]` is the SENSOR channel (0 position, 1 velocity, 2 pressure)
  // of the estimator's input y[j] (the generated header's kMeasured), `delay_samples` (0 | 1)
  // the command delay it was designed for (its kDelaySamples). The estimator starts reset.
  constexpr Axis(const Ctrl& controller, const Gains& gains, const Scaling<kN, kR>& s,
                 const Est& estimator, const std::size_t (&measured)[kP], int delay_samples,
                 const SupervisorConfig& cfg = {}) noexcept requires(!kFullState)
      : Axis(controller, gains, s, cfg) {
    est_.est = estimator;
    for (std::size_t j = 0; j < kP; ++j) est_.measured[j] = measured[j];
    est_.delay = delay_samples;
    est_.est.reset();
  }

  // Event-driven: consumes one frame; a SENSOR frame runs a cycle. Returns true when `out`
  // holds a COMMAND to send.
  constexpr bool on_frame(std::uint32_t id, const std::uint8_t* data, std::size_t len,
                          protocol::Payload& out) noexcept {
    receive(id, data, len);
    if (id != protocol::SensorMsg::kId) return false;
    return cycle(out);
  }

  // Periodic: stores one received frame (the newest of each message counts in the next cycle).
  constexpr void receive(std::uint32_t id, const std::uint8_t* data, std::size_t len) noexcept {
    using namespace protocol;
    if (id == ReferenceMsg::kId) {
      if (count(reference_.receive(data, len))) ++counters_.reference_ok;
    } else if (id == SensorMsg::kId) {
      if (count(sensor_.receive(data, len))) ++counters_.sensor_ok;
    } else {
      ++counters_.foreign_ids;
    }
  }

  // Runs one control cycle on what was received since the last cycle. Returns true when `out`
  // holds a COMMAND to send (a cycle without a new valid sample sends nothing: the valve holds
  // the last command, and the supervisor decides whether that may go on).
  constexpr bool cycle(protocol::Payload& out) noexcept {
    using protocol::E2ECheck;
    ++counters_.cycles;

    // 1. receive: the E2E check of what arrived since the last cycle.
    (void)reference_.check();
    const E2ECheck s_check = sensor_.check();
    account(s_check);
    const protocol::SensorMsg& sample = sensor_.latest();
    if (arrived_intact(s_check)) cycle_counter_ = sample.counter;
    const bool new_sample = is_new_sample(s_check);

    // 2. check: plausibility of a new sample.
    bool plausible = true;
    if (new_sample) {
      plausible = plausibility_.check(sample, s_check, sensor_.lost(), last_command_raw_);
      if (!plausible) ++counters_.implausible;
    }
    // After WRONG_SEQUENCE the sample is new but not in sequence: not usable for control.
    const bool usable = new_sample && plausible && sensor_.valid() && reference_.valid() &&
                        s_check != E2ECheck::kWrongSequence;

    // 3. supervise: the state machine's transition, carried out on the controller.
    Supervisor::Inputs in;
    in.implausible = new_sample && !plausible;
    in.usable = usable;
    in.sensor_valid = sensor_.valid();
    in.has_reference = reference_.has_held();
    in.enable_request = reference_.held().enable_request;
    apply(supervisor_.update(in), sample);

    // 4. step and encode: every new sample is answered, except in a tolerated gap while running
    // (the valve holds the last command). Written out here, not in a member function of its
    // own: GCC kept that one out of line in the PIL images (tools/mcu-report: +56 B of cycle
    // stack on the Cortex-M0+, +9 instructions per full cycle on the Cortex-M4F).
    if (!new_sample) return false;
    if (!usable && supervisor_.running()) return false;
    protocol::CommandMsg c;
    c.sensor_counter = sample.counter;
    if (supervisor_.running()) {
      const protocol::ReferenceMsg& ref = reference_.held();
      Value x[kN];
      if constexpr (kFullState) {
        to_values(sample, x);
      } else {
        estimate(sample, x);
      }
      if (ref.counter != sample.counter) ++counters_.reference_stale;
      const auto r = ctrl_.step(x, pos_to_y_(sample.position), gains_.y(ref.position_ref));
      if constexpr (!kFullState) {
        // the command the valve holds over this sample: last_u_ (the previous one) still
        Value y[kP];
        to_measured(sample, y);
        est_.est.advance(y, est_.delay != 0 ? last_u_ : r.u);
      }
      if (r.saturated) ++counters_.saturated;
      c.valve_voltage = gains_.u(r.u);
      c.im_contribution = gains_.u(r.v);
      c.state = protocol::ControllerState::kRunning;
      c.saturated = r.saturated;
      c.aw_held = r.held;
      last_u_ = r.u;
      last_command_raw_ = static_cast<std::int16_t>(c.valve_voltage);  // |u| <= 10 V: fits
    } else {
      c.valve_voltage = 0;  // safe state: the null command
      c.im_contribution = 0;
      c.state = state();
      last_u_ = Value{};
      last_command_raw_ = 0;
    }
    c.counter = tx_counter_;
    tx_counter_ = static_cast<std::uint8_t>((tx_counter_ + 1u) % protocol::kCounterModulo);
    protocol::encode(c, out);
    ++counters_.commands;
    return true;
  }

  // SYNC-paced: one cycle for the SYNC frame with this alive counter (its STATUS reports it).
  constexpr bool cycle_on_sync(std::uint8_t sync_counter, protocol::Payload& out) noexcept {
    const bool sent = cycle(out);
    cycle_counter_ = sync_counter;
    return sent;
  }

  // The caller's watchdog saw no cycle trigger (SYNC) for far longer than N periods: the data
  // can no longer be current, whatever the E2E windows last said. Safe state at once.
  constexpr void time_base_lost() noexcept {
    apply(supervisor_.time_base_lost(), sensor_.latest());
  }

  // The heartbeat frame (sent by the caller at its own rate).
  constexpr void make_status(protocol::Payload& out) noexcept {
    protocol::StatusMsg m;
    m.counter = status_counter_;
    status_counter_ = static_cast<std::uint8_t>((status_counter_ + 1u) % protocol::kCounterModulo);
    m.state = state();
    m.fault_code = static_cast<std::uint16_t>(fault());
    m.overruns = static_cast<std::uint16_t>(overruns_ > protocol::StatusMsg::kOverrunsMax
                                                ? protocol::StatusMsg::kOverrunsMax
                                                : overruns_);
    m.cycle_counter = cycle_counter_;
    const std::uint32_t errs = counters_.crc_errors + counters_.wrong_length;
    m.rx_errors = static_cast<std::uint16_t>(errs > 0xFFFFu ? 0xFFFFu : errs);
    protocol::encode(m, out);
  }

  // Control-cycle overruns seen by the caller's timer, reported in STATUS.
  constexpr void set_overruns(std::uint32_t n) noexcept { overruns_ = n; }

  [[nodiscard]] constexpr protocol::ControllerState state() const noexcept {
    return supervisor_.controller_state();
  }
  [[nodiscard]] constexpr FaultCode fault() const noexcept { return supervisor_.fault(); }
  [[nodiscard]] constexpr bool running() const noexcept { return supervisor_.running(); }
  [[nodiscard]] constexpr const AxisCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] constexpr const Ctrl& controller() const noexcept { return ctrl_; }
  [[nodiscard]] constexpr const Est& estimator() const noexcept requires(!kFullState) {
    return est_.est;
  }
  [[nodiscard]] constexpr Value last_command() const noexcept { return last_u_; }
  [[nodiscard]] constexpr protocol::E2EState sensor_state() const noexcept {
    return sensor_.state();
  }

 private:
  constexpr void to_values(const protocol::SensorMsg& s, Value (&x)[kN]) const noexcept {
    x[0] = gains_.x[0](s.position);
    x[1] = gains_.x[1](s.velocity);
    x[2] = gains_.x[2](s.pressure);
  }

  // The estimator's input: the measured channels only (the others are not read).
  constexpr void to_measured(const protocol::SensorMsg& s, Value (&y)[kP]) const noexcept
      requires(!kFullState) {
    for (std::size_t j = 0; j < kP; ++j) {
      const std::size_t c = est_.measured[j];
      y[j] = c == 0 ? gains_.x[0](s.position)
                    : (c == 1 ? gains_.x[1](s.velocity) : gains_.x[2](s.pressure));
    }
  }
  constexpr void estimate(const protocol::SensorMsg& s, Value (&x)[kN]) const noexcept
      requires(!kFullState) {
    Value y[kP];
    to_measured(s, y);
    est_.est.estimate(y, x);
  }

  // The supervisor's decision on the controller. `sample`: this cycle's sample (kStart and
  // kRecover come only with a usable one).
  constexpr void apply(Supervisor::Action a, const protocol::SensorMsg& sample) noexcept {
    switch (a) {
      case Supervisor::Action::kNone: break;
      case Supervisor::Action::kSafeState:
        ctrl_.disable();  // null command from now on, internal model frozen
        last_u_ = Value{};
        last_command_raw_ = 0;
        ++counters_.safe_state_entries;
        break;
      case Supervisor::Action::kStop: ctrl_.disable(); break;
      case Supervisor::Action::kRecover: ++counters_.recoveries; [[fallthrough]];
      case Supervisor::Action::kStart: {
        Value x[kN];
        if constexpr (kFullState) {
          to_values(sample, x);
        } else {
          // the estimator restarts from w = 0 (its transient decays at the observer's poles)
          est_.est.reset();
          estimate(sample, x);
        }
        ctrl_.enable(x, Value{});  // the valve holds 0 V in the safe state
        break;
      }
    }
  }

  constexpr void account(protocol::E2ECheck c) noexcept {
    using protocol::E2ECheck;
    if (c == E2ECheck::kNoNewData) ++counters_.no_new_data;
    if (c == E2ECheck::kRepeated) ++counters_.sensor_repeated;
    if (c == E2ECheck::kOkSomeLost || c == E2ECheck::kWrongSequence)
      counters_.sensor_lost += sensor_.lost();
  }

  constexpr bool count(protocol::DecodeError e) noexcept {
    if (e == protocol::DecodeError::kCrcError) ++counters_.crc_errors;
    if (e == protocol::DecodeError::kWrongLength) ++counters_.wrong_length;
    return e == protocol::DecodeError::kOk;
  }

  Ctrl ctrl_;
  Gains gains_;
  RawToValue<Value> pos_to_y_;
  SensorReceiver sensor_;
  ReferenceReceiver reference_;
  Plausibility plausibility_;
  Supervisor supervisor_;
  std::uint32_t overruns_ = 0;
  std::uint8_t tx_counter_ = 0;
  std::uint8_t status_counter_ = 0;
  std::uint8_t cycle_counter_ = 0;  // trigger of the last cycle, reported in STATUS
  AxisCounters counters_{};
  Value last_u_{};
  std::int16_t last_command_raw_ = 0;  // the last COMMAND's valve voltage (raw): the valve holds it
  [[no_unique_address]] detail::EstimatorStage<Est> est_{};
};

}  // namespace imptrack::app
