// The plant's loop: one control cycle per step k, in one of three modes.
//
// Every cycle sends REFERENCE(k) (y_r, the supervisor role: after the firmware reports a fault,
// EnableRequest is pulsed low every kResetEvery cycles as a fault reset) and SENSOR(k) (the
// state, with optional noise), then closes the period as the mode says:
//   lockstep      waits for COMMAND(k) (matched by its SensorCounter), then steps the plant.
//                 --delay 0: COMMAND(k) acts over [kT, (k+1)T); --delay 1: over [(k+1)T, (k+2)T).
//                 Deterministic: the CSV depends on nothing but the inputs.
//   realtime      periods on an absolute CLOCK_MONOTONIC grid, integrated in sub-steps; a command
//                 acts from the next sub-step boundary after its arrival.
//   sync frames   sends SYNC(k) (the firmware's cycle trigger) and ends the period at the
//                 firmware's STATUS for cycle k (or a wall-clock timeout); the newest COMMAND acts
//                 over the next period.
// In the paced modes (realtime, sync frames) missing commands count, and after
// command_loss_periods the configured reaction applies (zero the valve, or hold).
//
// The loop is generic over the bus (any hal::CanPort: SocketCAN in imptrack-plant; an in-process
// bus for a runner that needs no kernel) and runs any model::ActuatorPlant (linear or nonlinear,
// plant_model.hpp builds it), so it owns no port, plant, file or option parsing.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <string>

#include "imptrack/hal/can.hpp"
#include "imptrack/hal/clock.hpp"
#include "imptrack/model/actuator.hpp"
#include "imptrack/model/plant.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/sil/runtime.hpp"
#include "outputs.hpp"

namespace imptrack::plant {

enum class Mode { kLockstep, kRealtime, kSyncFrames };

// What the loop needs from the options (main.cpp fills it; the values are checked there).
struct LoopConfig {
  Mode mode = Mode::kLockstep;
  std::string bus;  // named in the failure reason
  double rate_hz = 1000.0;
  long steps = 0;
  long window_start = 0;           // first step of the error statistics
  int delay = 1;                   // lockstep
  double time_scale = 1.0;         // realtime
  int substeps = 1;                // realtime; the plant is discretised at 1 / (rate x substeps)
  double cycle_timeout_s = 0.05;   // sync frames
  double command_timeout_s = 5.0;  // lockstep
  double wait_firmware_s = 10.0;
  double ref_amplitude = 0.02, ref_omega = 0.2;
  double u_limit = 10.0;
  std::uint64_t noise_seed = 0;
  SensorModel sensors;
  bool zero_on_command_loss = true;  // false: hold the last command
  int command_loss_periods = 5;
  // The SENSOR frame's layout (a spec's plant: spec_sensor_layout); state i of the plant goes
  // out as the layout's signal i.
  const protocol::SensorLayout* sensor_layout = &protocol::kHydraulicSensor;
};

struct LoopResult {
  Stats stats;
  std::int64_t grid_overruns = 0;  // realtime: re-anchorings of the period grid
  std::string failure;             // why the run failed (empty: it did not)
};

// Waits until deadline_ns (CLOCK_MONOTONIC) for a frame: the port's own absolute-deadline
// receive when it has one (SocketCanPort::receive_until), else receive with the time left.
template <hal::CanPort Port>
hal::Status receive_until(Port& port, hal::CanFrame& f, hal::RxInfo& info,
                          std::int64_t deadline_ns) {
  if constexpr (requires { port.receive_until(f, info, deadline_ns); }) {
    return port.receive_until(f, info, deadline_ns);
  } else {
    return port.receive(f, info, std::max<std::int64_t>(deadline_ns - hal::monotonic_ns(), 0));
  }
}

template <hal::CanPort Port>
class PlantLoop {
 public:
  // `plant` steps 1 / (rate x substeps); `csv` may be null (no signals file). `reference`, when
  // given, generates y_r (a spec's reference class, sampled at the control rate; one step per
  // cycle) instead of ref_amplitude sin(ref_omega t).
  PlantLoop(const LoopConfig& cfg, Port& port, model::ActuatorPlant& plant, std::FILE* csv,
            model::DiscreteExosystem* reference = nullptr)
      : cfg_(cfg),
        port_(port),
        plant_(plant),
        csv_(csv),
        reference_(reference),
        t_s_(1.0 / cfg.rate_hz),
        sub_(cfg.mode == Mode::kRealtime ? cfg.substeps : 1),
        rng_(cfg.noise_seed),
        // Wall-clock length of a sub-step: the simulated one stretched by --time-scale.
        sub_ns_(static_cast<std::int64_t>(t_s_ * cfg.time_scale / sub_ * 1e9 + 0.5)),
        period_ns_rt_(sub_ns_ * sub_) {}

  // The firmware announces itself with a STATUS frame when its port is open (like a CANopen
  // boot-up message); starting before that would lose SENSOR(0). False with the reason set.
  bool wait_firmware() {
    if (cfg_.wait_firmware_s <= 0) return true;
    const std::int64_t deadline =
        hal::monotonic_ns() + static_cast<std::int64_t>(cfg_.wait_firmware_s * 1e9);
    bool up = false;
    while (!up) {
      hal::CanFrame f;
      hal::RxInfo info;
      const hal::Status rs = receive_until(port_, f, info, deadline);
      if (rs.code == hal::Errc::kTimeout) break;
      if (rs.ok() && !f.error && f.id == protocol::StatusMsg::kId) up = true;
    }
    if (!up) {
      char why[160];
      std::snprintf(why, sizeof why, "no STATUS frame from the firmware on %s within %.1f s",
                    cfg_.bus.c_str(), cfg_.wait_firmware_s);
      result_.failure = why;
    }
    return up;
  }

  // wait_firmware(), then every step until the end or a failure.
  LoopResult run() {
    wait_firmware();
    for (long k = 0; result_.failure.empty() && k < cfg_.steps; ++k) {
      if (!step(k)) break;
    }
    if (result_.failure.empty()) in_physical_range();  // the state after the last step
    return result_;
  }

  // False, with the failure set, once the plant has stopped outside its physical range (a
  // nonlinear plant's pressure far above the supply, a state that is not finite): the run ends
  // there, it never goes on from a clamped state.
  bool in_physical_range() {
    const char* why = plant_.physical_fault();
    if (why == nullptr) return true;
    result_.failure = std::string("the plant left its physical range: ") + why;
    return false;
  }

  // One control cycle; false when the run failed (the reason is set).
  bool step(long k) {
    const double t = static_cast<double>(k) * t_s_;
    double yr = 0.0;
    if (reference_ != nullptr) {
      yr = reference_->output();
      reference_->step();
    } else {
      yr = cfg_.ref_amplitude * std::sin(cfg_.ref_omega * t);
    }
    if (!in_physical_range()) return false;
    const model::ActuatorState x = plant_.state();
    send_cycle_frames(k, yr, x);
    const double e = x.x_p - yr;
    if (k >= cfg_.window_start) {
      st().max_abs_error_window = std::fmax(st().max_abs_error_window, std::fabs(e));
      st().sum_sq_window += e * e;
      ++st().n_window;
    }
    CsvRow row{k, t, yr, x.x_p, x.v_p, x.p_l, 0.0, std::nan(""), 0.0, e};
    bool ok = true;
    switch (cfg_.mode) {
      case Mode::kSyncFrames: sync_frame_period(k, row); break;
      case Mode::kLockstep: ok = lockstep_period(k, row); break;
      case Mode::kRealtime: realtime_period(k, row); break;
    }
    if (!ok) return false;
    ++st().steps;
    counter_ = static_cast<std::uint8_t>((counter_ + 1) % protocol::kCounterModulo);
    return true;
  }

  const LoopResult& result() const { return result_; }

 private:
  // Supervisor role: after the firmware reports a fault, pulse EnableRequest low for one cycle
  // (a fault reset, rising edge) every kResetEvery cycles until it runs again.
  static constexpr long kResetEvery = 50;
  static constexpr long kResetsSaid = 3;  // fault resets reported on stderr

  Stats& st() { return result_.stats; }

  void send(std::uint32_t id, const protocol::Payload& p) {
    if (!imptrack::sil::send_payload(port_, id, p)) ++st().send_failures;
  }

  void send_cycle_frames(long k, double yr, const model::ActuatorState& x) {
    protocol::ReferenceMsg ref;
    ref.counter = counter_;
    ref.position_ref = protocol::ReferenceMsg::kPositionRef.to_raw(yr);
    bool pulse = false;
    if (fw_state_ == static_cast<int>(protocol::ControllerState::kFault) &&
        since_reset_ >= kResetEvery) {
      pulse = true;
      since_reset_ = 0;
      ++st().fault_resets;
      // The first few said; a firmware that stays in FAULT (a refused configuration) would
      // otherwise fill the log with one line per reset. The summary counts them all.
      if (st().fault_resets <= kResetsSaid) {
        std::fprintf(stderr, "imptrack-plant: step %ld: firmware reports a fault; fault reset%s\n",
                     k,
                     st().fault_resets == kResetsSaid
                         ? " (further resets are counted in the summary's fault_resets)"
                         : "");
      }
    }
    ++since_reset_;
    ref.enable_request = !pulse;
    protocol::SensorMsg sen;
    sen.counter = counter_;
    // Without noise the draws are skipped (x + 0 * g == x): they were a fifth of an in-process
    // step. With any noise all three are drawn, so each channel's stream stays the same.
    const bool noisy = cfg_.sensors.noise_position != 0.0 || cfg_.sensors.noise_velocity != 0.0 ||
                       cfg_.sensors.noise_pressure != 0.0;
    // The sensor's encoder: the layout's signals (an absent one is not sent).
    const protocol::SensorLayout& layout = *cfg_.sensor_layout;
    double x_meas = noisy ? x.x_p + cfg_.sensors.noise_position * gauss_(rng_) : x.x_p;
    if (cfg_.sensors.position_resolution > 0.0) {
      x_meas = cfg_.sensors.position_resolution *
               std::nearbyint(x_meas / cfg_.sensors.position_resolution);
    }
    sen.position = layout.x[0].signal.to_raw(x_meas);
    sen.velocity = layout.x[1].signal.to_raw(
        noisy ? x.v_p + cfg_.sensors.noise_velocity * gauss_(rng_) : x.v_p);
    sen.pressure = layout.x[2].signal.to_raw(
        (noisy ? x.p_l + cfg_.sensors.noise_pressure * gauss_(rng_) : x.p_l) +
        cfg_.sensors.pressure_offset);
    protocol::Payload p{};
    protocol::encode(ref, p);
    if constexpr (requires(std::size_t n) { port_.send_many(nullptr, 0, n); }) {
      // Back to back in one call: the firmware is woken once for both.
      hal::CanFrame f[2] = {imptrack::sil::payload_frame(protocol::ReferenceMsg::kId, p), {}};
      protocol::encode(sen, layout, p);
      f[1] = imptrack::sil::payload_frame(protocol::SensorMsg::kId, p);
      std::size_t failed = 0;
      (void)port_.send_many(f, 2, failed);
      st().send_failures += static_cast<decltype(st().send_failures)>(failed);
    } else {
      send(protocol::ReferenceMsg::kId, p);
      protocol::encode(sen, layout, p);
      send(protocol::SensorMsg::kId, p);
    }
    ++st().sensor_frames;
  }

  bool decode_command(const hal::CanFrame& f, protocol::CommandMsg& c) {
    if (f.error) return false;
    if (f.id != protocol::CommandMsg::kId) {
      ++st().foreign_frames;
      return false;
    }
    if (protocol::decode(f.data.data(), f.len, c) != protocol::DecodeError::kOk) {
      ++st().command_bad;
      return false;
    }
    ++st().command_frames;
    fw_state_ = static_cast<int>(c.state);
    if (c.state == protocol::ControllerState::kFault) ++st().fw_fault_commands;
    return true;
  }

  double clamp_u(double u) const { return std::fmax(-cfg_.u_limit, std::fmin(cfg_.u_limit, u)); }

  // Paced modes: a valid COMMAND received in this period (matched or not to SENSOR(k)) becomes
  // the command to apply, clamped to the valve's input range.
  double accept_command(const protocol::CommandMsg& c) {
    if (c.sensor_counter == counter_) {
      ++st().commands_matched;
    } else {
      ++st().commands_unmatched;
    }
    return clamp_u(protocol::CommandMsg::kValveVoltage.to_physical(c.valve_voltage));
  }

  // Paced modes: a period without a valid COMMAND counts; after command_loss_periods the
  // configured reaction (zero: the valve's spring-centred null; hold: keep the last command).
  void command_loss_check(long k, double u_cmd) {
    if (!std::isnan(u_cmd)) {
      periods_without_command_ = 0;
      return;
    }
    if (++periods_without_command_ != cfg_.command_loss_periods) return;
    ++st().command_loss_events;
    std::fprintf(stderr, "imptrack-plant: step %ld: no valid COMMAND for %d periods: %s\n", k,
                 cfg_.command_loss_periods,
                 cfg_.zero_on_command_loss ? "valve to 0 V" : "holding the last command");
    if (cfg_.zero_on_command_loss) u_applied_ = 0.0;
  }

  void write_row(CsvRow& row, bool with_u_cmd) {
    if (csv_ == nullptr) return;
    row.f_l = plant_.disturbance();
    row.u_applied = u_applied_;
    write_csv_row(csv_, row, with_u_cmd);
  }

  void sync_frame_period(long k, CsvRow& row) {
    double u_cmd = std::nan("");
    protocol::SyncMsg y;
    y.counter = counter_;
    protocol::Payload p{};
    protocol::encode(y, p);
    send(protocol::SyncMsg::kId, p);
    // The period ends with the firmware's STATUS for this cycle (or the timeout); the newest
    // COMMAND received meanwhile acts over the next period.
    const std::int64_t deadline =
        hal::monotonic_ns() + static_cast<std::int64_t>(cfg_.cycle_timeout_s * 1e9);
    for (;;) {
      hal::CanFrame f;
      hal::RxInfo info;
      const hal::Status rs = receive_until(port_, f, info, deadline);
      if (rs.code == hal::Errc::kTimeout) {
        ++st().cycle_timeouts;
        break;
      }
      if (!rs.ok() || f.error) continue;
      if (f.id == protocol::StatusMsg::kId) {
        protocol::StatusMsg sm;
        if (protocol::decode(f.data.data(), f.len, sm) != protocol::DecodeError::kOk) {
          ++st().status_bad;
          continue;
        }
        fw_state_ = static_cast<int>(sm.state);
        if (sm.cycle_counter == counter_) break;
        continue;  // a late STATUS of an earlier cycle
      }
      protocol::CommandMsg c;
      if (!decode_command(f, c)) continue;
      u_cmd = accept_command(c);
    }
    row.u_cmd = u_cmd;
    write_row(row, true);
    plant_.step(u_applied_);
    st().peak_abs_u = std::fmax(st().peak_abs_u, std::fabs(u_applied_));
    if (!std::isnan(u_cmd)) u_applied_ = u_cmd;  // acts over the next period
    command_loss_check(k, u_cmd);
  }

  bool lockstep_period(long k, CsvRow& row) {
    double u_cmd = std::nan("");
    // Wait for COMMAND(k); anything else is counted and skipped.
    const std::int64_t deadline =
        hal::monotonic_ns() + static_cast<std::int64_t>(cfg_.command_timeout_s * 1e9);
    bool got = false;
    while (!got) {
      hal::CanFrame f;
      hal::RxInfo info;
      const hal::Status rs = receive_until(port_, f, info, deadline);
      if (rs.code == hal::Errc::kTimeout) break;
      if (!rs.ok()) continue;
      protocol::CommandMsg c;
      if (!decode_command(f, c)) continue;
      if (c.sensor_counter != counter_) {
        ++st().commands_unmatched;
        continue;
      }
      ++st().commands_matched;
      u_cmd = clamp_u(protocol::CommandMsg::kValveVoltage.to_physical(c.valve_voltage));
      got = true;
    }
    if (!got) {
      ++st().timeouts;
      char why[160];
      std::snprintf(why, sizeof why, "COMMAND for step %ld not received within %.1f s", k,
                    cfg_.command_timeout_s);
      result_.failure = why;
      return false;
    }
    if (cfg_.delay == 0) {
      u_applied_ = u_cmd;
    } else {
      u_applied_ = u_next_;
      u_next_ = u_cmd;
    }
    row.u_cmd = u_cmd;
    write_row(row, true);
    st().peak_abs_u = std::fmax(st().peak_abs_u, std::fabs(u_applied_));
    plant_.step(u_applied_);
    return true;
  }

  void realtime_period(long k, CsvRow& row) {
    double u_cmd = std::nan("");
    // Integrate this period in sub-steps; commands take effect at the next sub-step boundary
    // after their arrival.
    // Periods on an absolute CLOCK_MONOTONIC grid t0 + k T: the sub-step boundaries are
    // deadlines on that grid (receive_until sleeps until each), so the last boundary of a
    // period is the start of the next and the rate does not drift with the work done. A
    // period that starts more than one period late re-anchors the grid (counted). t0 is half
    // a period after the firmware's STATUS frame, so SENSOR frames arrive mid-way between two
    // firmware cycles.
    if (k == 0) grid_t0_ = hal::monotonic_ns() + period_ns_rt_ / 2;
    std::int64_t period_start = grid_t0_ + grid_k_ * period_ns_rt_;
    // Late periods catch up (their sub-step deadlines have passed, so they run back to
    // back): the mean rate stays the control rate. Only a stall of more than kMaxCatchUp
    // periods re-anchors the grid and loses those periods (counted in grid_overruns).
    constexpr std::int64_t kMaxCatchUp = 50;
    if (const std::int64_t late = hal::monotonic_ns() - period_start;
        late > kMaxCatchUp * period_ns_rt_) {
      grid_t0_ += (late / period_ns_rt_) * period_ns_rt_;
      period_start = grid_t0_ + grid_k_ * period_ns_rt_;
      ++result_.grid_overruns;
    }
    ++grid_k_;
    write_row(row, false);  // the command of this period is not known yet: "nan"
    for (int j = 0; j < sub_; ++j) {
      const std::int64_t boundary = period_start + (j + 1) * sub_ns_;
      for (;;) {
        hal::CanFrame f;
        hal::RxInfo info;
        const hal::Status rs = receive_until(port_, f, info, boundary);
        if (!rs.ok()) break;  // timeout: this sub-step's boundary reached
        protocol::CommandMsg c;
        if (!decode_command(f, c)) continue;
        u_cmd = accept_command(c);
      }
      plant_.step(u_applied_);  // the command held over this sub-step
      st().peak_abs_u = std::fmax(st().peak_abs_u, std::fabs(u_applied_));
      if (!std::isnan(u_cmd)) u_applied_ = u_cmd;
    }
    command_loss_check(k, u_cmd);
  }

  const LoopConfig cfg_;
  Port& port_;
  model::ActuatorPlant& plant_;
  std::FILE* csv_;
  model::DiscreteExosystem* reference_;
  const double t_s_;
  const int sub_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> gauss_{0.0, 1.0};
  const std::int64_t sub_ns_;
  const std::int64_t period_ns_rt_;
  LoopResult result_;
  double u_applied_ = 0.0;  // held command acting now
  double u_next_ = 0.0;     // delay 1: the command that acts from the next step
  std::uint8_t counter_ = 0;
  int fw_state_ = -1;
  long since_reset_ = kResetEvery;
  long periods_without_command_ = 0;
  std::int64_t grid_t0_ = 0, grid_k_ = 0;
};

}  // namespace imptrack::plant
