// Supervisor stage of the axis application: the fault reaction in the manner of CiA 402, as an
// explicit state machine. It decides; the axis carries the decision out on the controller.
//
// States (what STATUS reports in brackets):
//   kStartUp     after construction, not yet enabled                          [SAFE_STATE]
//   kRunning     the controller steps on each new usable sample              [RUNNING]
//   kStopped     EnableRequest withdrawn while running: a controlled stop     [SAFE_STATE]
//   kFault       safe state after a fault (0 V, internal model frozen), the   [FAULT]
//                EMCY-style fault code held; waits for a fault reset
//   kResetArmed  a fault reset (rising edge of EnableRequest) came while the  [FAULT]
//                data was usable; waits for M usable cycles
//
// Per cycle, from the receiver and plausibility stages (Inputs): whether a new sample came and
// whether it was plausible, whether it is usable (new, plausible, both E2E windows VALID, not
// out of sequence), whether the SENSOR window is VALID, and the REFERENCE in force. From these
// the supervisor keeps two runs and the enable edge (Guards):
//   timed_out    no usable sample for N = invalid_cycles_to_safe cycles in a row
//   ready        usable, M = valid_cycles_to_recover usable cycles in a row, EnableRequest set
//   reset_edge   rising edge of EnableRequest (the fault reset)
//   stop         a REFERENCE is in force and its EnableRequest is clear
//
// Transition table (first matching row of the state wins; no row: stay, no action):
//   state        guard                  next         action     fault code
//   kRunning     implausible            kFault       kSafeState kSensorImplausible
//   kRunning     timed_out              kFault       kSafeState kSensorTimeout if the SENSOR
//                                                               window is not VALID, else
//                                                               kReferenceTimeout
//   kRunning     stop                   kStopped     kStop      (none)
//   kStartUp     ready                  kRunning     kStart     (none)
//   kStopped     ready                  kRunning     kStart     (none)
//   kFault       ready and reset_edge   kRunning     kRecover   cleared
//   kFault       reset_edge and usable  kResetArmed  -          kept
//   kResetArmed  not usable             kFault       -          kept (the reset is forgotten)
//   kResetArmed  ready                  kRunning     kRecover   cleared
// refuse() (a configuration that cannot run: FaultCode::kSensorLayout) puts it in kFault for
// good, outside the table. The first start needs no edge (there is no fault to reset); after a
// fault the edge must come while the data is usable, and counts only while it stays usable. A lost
// time base (time_base_lost(), the caller's SYNC watchdog) enters kFault with kSensorTimeout from
// kRunning, forgets an armed reset, and restarts both runs as if N cycles had been missed.
//
// Execution context: the control task, once per cycle; integer comparisons only.
#pragma once

#include <cstdint>

#include "imptrack/app/config.hpp"
#include "imptrack/protocol/messages.hpp"

namespace imptrack::app {

class Supervisor {
 public:
  enum class State : std::uint8_t { kStartUp, kRunning, kStopped, kFault, kResetArmed };

  // What the axis does to the controller on a transition.
  enum class Action : std::uint8_t {
    kNone,
    kSafeState,  // disable: null command, internal model frozen; count a safe-state entry
    kStop,       // disable (controlled stop, not a fault)
    kStart,      // enable bumplessly from the 0 V the valve holds
    kRecover,    // kStart after a fault reset; count a recovery
  };

  // One cycle's events from the receiver and plausibility stages.
  struct Inputs {
    bool implausible = false;     // a new sample came and failed the plausibility stage
    bool usable = false;          // new, plausible, both E2E windows VALID, in sequence
    bool sensor_valid = false;    // the SENSOR E2E window is VALID
    bool has_reference = false;   // a REFERENCE is in force
    bool enable_request = false;  // its EnableRequest
  };

  // The conditions the transition table is written in (derived from Inputs and the runs).
  struct Guards {
    bool implausible = false;
    bool timed_out = false;
    bool stop = false;
    bool usable = false;
    bool ready = false;
    bool reset_edge = false;
    bool sensor_valid = false;
  };

  struct Transition {
    State next;
    Action action;
    FaultCode fault;  // the fault code held in `next`
  };

  // The transition table, a pure function: `fault` is the code held in `s`.
  static constexpr Transition transition(State s, FaultCode fault, const Guards& g) noexcept {
    switch (s) {
      case State::kRunning:
        if (g.implausible)
          return {State::kFault, Action::kSafeState, FaultCode::kSensorImplausible};
        if (g.timed_out) {
          return {State::kFault, Action::kSafeState,
                  g.sensor_valid ? FaultCode::kReferenceTimeout : FaultCode::kSensorTimeout};
        }
        if (g.stop) return {State::kStopped, Action::kStop, FaultCode::kNone};
        break;
      case State::kStartUp:
      case State::kStopped:
        if (g.ready) return {State::kRunning, Action::kStart, FaultCode::kNone};
        break;
      case State::kFault:
        if (g.ready && g.reset_edge) return {State::kRunning, Action::kRecover, FaultCode::kNone};
        if (g.reset_edge && g.usable) return {State::kResetArmed, Action::kNone, fault};
        break;
      case State::kResetArmed:
        if (!g.usable) return {State::kFault, Action::kNone, fault};
        if (g.ready) return {State::kRunning, Action::kRecover, FaultCode::kNone};
        break;
    }
    return {s, Action::kNone, fault};
  }

  constexpr explicit Supervisor(const SupervisorConfig& cfg) noexcept
      : invalid_cycles_to_safe_(cfg.invalid_cycles_to_safe),
        valid_cycles_to_recover_(cfg.valid_cycles_to_recover) {}

  // One cycle: updates the runs and the enable edge, takes the transition, returns its action.
  constexpr Action update(const Inputs& in) noexcept {
    if (refused_) return Action::kNone;
    invalid_run_ =
        in.usable ? 0 : static_cast<std::uint8_t>(invalid_run_ < 255 ? invalid_run_ + 1 : 255);
    valid_run_ =
        in.usable ? static_cast<std::uint16_t>(valid_run_ < 65535 ? valid_run_ + 1 : 65535) : 0;
    const bool enable_now = in.has_reference && in.enable_request;
    Guards g;
    g.implausible = in.implausible;
    g.timed_out = invalid_run_ >= invalid_cycles_to_safe_;
    g.stop = in.has_reference && !in.enable_request;
    g.usable = in.usable;
    g.ready = in.usable && valid_run_ >= valid_cycles_to_recover_ && enable_now;
    g.reset_edge = enable_now && !enable_prev_;
    g.sensor_valid = in.sensor_valid;
    if (in.has_reference) enable_prev_ = enable_now;
    const Transition t = transition(state_, fault_, g);
    state_ = t.next;
    fault_ = t.fault;
    return t.action;
  }

  // A configuration the axis cannot run (FaultCode::kSensorLayout): kFault with `code` for
  // good. No transition leaves it, a fault reset included. Called at construction, before the
  // first cycle.
  constexpr void refuse(FaultCode code) noexcept {
    state_ = State::kFault;
    fault_ = code;
    refused_ = true;
  }
  [[nodiscard]] constexpr bool refused() const noexcept { return refused_; }

  // The caller's watchdog saw no cycle trigger for far longer than N periods. Returns the
  // action (kSafeState when the axis was running).
  constexpr Action time_base_lost() noexcept {
    Action a = Action::kNone;
    if (refused_) return a;
    if (state_ == State::kRunning) {
      fault_ = FaultCode::kSensorTimeout;
      a = Action::kSafeState;
    }
    if (state_ == State::kRunning || state_ == State::kResetArmed) state_ = State::kFault;
    invalid_run_ = invalid_cycles_to_safe_;
    valid_run_ = 0;
    return a;
  }

  [[nodiscard]] constexpr State state() const noexcept { return state_; }
  [[nodiscard]] constexpr FaultCode fault() const noexcept { return fault_; }
  [[nodiscard]] constexpr bool running() const noexcept { return state_ == State::kRunning; }
  [[nodiscard]] constexpr protocol::ControllerState controller_state() const noexcept {
    if (state_ == State::kRunning) return protocol::ControllerState::kRunning;
    return fault_ == FaultCode::kNone ? protocol::ControllerState::kSafeState
                                      : protocol::ControllerState::kFault;
  }

 private:
  std::uint8_t invalid_cycles_to_safe_;
  std::uint16_t valid_cycles_to_recover_;
  State state_ = State::kStartUp;
  FaultCode fault_ = FaultCode::kNone;
  std::uint8_t invalid_run_ = 0;
  std::uint16_t valid_run_ = 0;
  bool enable_prev_ = false;
  bool refused_ = false;
};

[[nodiscard]] constexpr const char* to_string(Supervisor::State s) noexcept {
  switch (s) {
    case Supervisor::State::kStartUp: return "START_UP";
    case Supervisor::State::kRunning: return "RUNNING";
    case Supervisor::State::kStopped: return "STOPPED";
    case Supervisor::State::kFault: return "FAULT";
    case Supervisor::State::kResetArmed: return "RESET_ARMED";
  }
  return "?";
}

}  // namespace imptrack::app
