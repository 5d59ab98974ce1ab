// In-process closed loop (no bus): the exact discrete plant and the firmware controller of any
// scalar type, with the sampled reference y_r(kT) = a sin(omega kT) and the load disturbance.
// Used by the unit tests, the benchmarks and the design tool's performance index.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Dense>

#include "imptrack/controller.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/plant.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/scaling.hpp"

namespace imptrack::model {

struct LoopSpec {
  Q q = kQNominal;
  double rate_hz = 1000.0;
  int delay_samples = 1;         // 0: u[k] acts over [kT, (k+1)T); 1: over [(k+1)T, (k+2)T)
  double duration_s = 60.0;
  double ref_amplitude = 0.02;   // m
  double ref_omega = 0.2;        // rad/s
  SineDisturbance disturbance{};
  double window_s = 10.0;        // error statistics over the last window_s seconds
  bool record = false;           // keep the trajectories
  // Pass the measurements, the reference and the command through the bus codec's resolution
  // (imptrack/protocol/messages.hpp), as the SIL does: the quantisation budget of the protocol.
  bool bus_quantisation = false;
};

struct LoopResult {
  long steps = 0;
  double max_abs_error_window = 0.0;  // m, over the last window_s
  double rms_error_window = 0.0;      // m
  double peak_abs_u = 0.0;            // V
  std::vector<double> t, y, y_r, u;   // when record is set
};

// Runs the loop from rest with the controller enabled bumplessly at t = 0. `scaling` converts
// physical signals into the controller's units (identity for float and double).
template <typename Value, typename Coef, std::size_t N, std::size_t R>
LoopResult run_closed_loop(Controller<Value, Coef, N, R>& ctrl, const LoopSpec& spec,
                           const Scaling<N, R>& scaling = Scaling<N, R>::identity()) {
  const StateSpace s = hydraulic_model(spec.q);
  static_assert(N == 3, "run_closed_loop drives the hydraulic plant (n = 3)");
  const double t_s = 1.0 / spec.rate_hz;
  DiscretePlant plant(s.a, s.b, s.d, s.c, t_s, spec.disturbance);
  const long steps = std::lround(spec.duration_s * spec.rate_hz);
  const long window_start = steps - std::lround(spec.window_s * spec.rate_hz);

  auto to_value = [](double v) { return from_double<Value>(v); };
  using protocol::CommandMsg;
  using protocol::ReferenceMsg;
  using protocol::SensorMsg;
  auto q = [&](const protocol::Signal& sig, double v) {
    return spec.bus_quantisation ? sig.to_physical(sig.to_raw(v)) : v;
  };
  const protocol::Signal* sensor_signal[3] = {&SensorMsg::kPosition, &SensorMsg::kVelocity,
                                              &SensorMsg::kPressure};
  Value x[N];
  auto sample = [&] {
    for (std::size_t j = 0; j < N; ++j) {
      x[j] = to_value(q(*sensor_signal[j], plant.x()(static_cast<Eigen::Index>(j))) / scaling.x[j]);
    }
  };
  sample();
  ctrl.enable(x, Value{});

  LoopResult r;
  r.steps = steps;
  double u_pending = 0.0;  // the command waiting one sample (delay 1)
  double sq = 0.0;
  long n_window = 0;
  for (long k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * t_s;
    const double yr = spec.ref_amplitude * std::sin(spec.ref_omega * t);
    const double y = plant.y();
    sample();
    const auto out = ctrl.step(x, to_value(q(SensorMsg::kPosition, y) / scaling.y),
                               to_value(q(ReferenceMsg::kPositionRef, yr) / scaling.y));
    const double u = q(CommandMsg::kValveVoltage, to_double(out.u) * scaling.u);
    const double e = y - yr;
    if (k >= window_start) {
      r.max_abs_error_window = std::max(r.max_abs_error_window, std::abs(e));
      sq += e * e;
      ++n_window;
    }
    r.peak_abs_u = std::max(r.peak_abs_u, std::abs(u));
    if (spec.record) {
      r.t.push_back(t);
      r.y.push_back(y);
      r.y_r.push_back(yr);
      r.u.push_back(u);
    }
    if (spec.delay_samples == 0) {
      plant.step(u);
    } else {
      plant.step(u_pending);
      u_pending = u;
    }
  }
  r.rms_error_window = n_window > 0 ? std::sqrt(sq / static_cast<double>(n_window)) : 0.0;
  return r;
}

}  // namespace imptrack::model
