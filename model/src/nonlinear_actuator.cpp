#include "imptrack/model/nonlinear_actuator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace imptrack::model {

namespace {

using S = ElectroHydraulicState;

// The turbulent root sqrt(|dp|) sign(dp), blended into laminar flow (linear in dp) below the
// transition pressure: smooth, odd, and within (p_tr / dp)^2 / 4 of the root far from 0.
double orifice_root(double dp, double p_tr) {
  return dp / std::sqrt(std::sqrt(dp * dp + p_tr * p_tr));
}

// tanh from one exp: std::tanh goes through expm1, and the two took over a third of the plant
// step's time (perf) against a twelfth for as many exps. Exact up to the rounding of exp near 0
// (absolute error below 3e-16, i.e. under 1e-13 N of a 300 N friction force); odd by
// construction, and saturating without overflow.
double smooth_sign(double x) {
  const double e = std::exp(-2.0 * std::fabs(x));
  return std::copysign((1.0 - e) / (1.0 + e), x);
}

S axpy(const S& s, const S& d, double a) {
  return {s.x_p + a * d.x_p, s.v_p + a * d.v_p, s.p1 + a * d.p1,
          s.p2 + a * d.p2,   s.x_v + a * d.x_v, s.w_v + a * d.w_v};
}

}  // namespace

namespace {

std::string bad(const char* field, double value, const char* why) {
  char buf[240];
  std::snprintf(buf, sizeof buf, "%s = %.6g: %s", field, value, why);
  return buf;
}

// The sub-steps that bring |lambda| h within the RK4 bound.
int substeps_for(double lambda, double period_s) {
  return static_cast<int>(std::ceil(lambda * period_s / kRk4StabilityBound));
}

}  // namespace

std::string check_physical(const ElectroHydraulicParams& p, const Q& q) {
  const HydraulicConstants& k = p.k;
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!positive(q.beta)) return bad("beta", q.beta, "the bulk modulus must be positive");
  if (!non_negative(q.ktp)) return bad("ktp", q.ktp, "the leakage coefficient must be >= 0");
  if (!positive(q.kf)) return bad("kf", q.kf, "the valve flow gain must be positive");
  if (!positive(k.volume)) return bad("volume", k.volume, "the chamber volume must be positive");
  if (!positive(k.area)) return bad("area", k.area, "the piston area must be positive");
  if (!positive(k.mass)) return bad("mass", k.mass, "the moving mass must be positive");
  if (!non_negative(k.damping)) return bad("damping", k.damping, "must be >= 0");
  if (!positive(k.spool_gain)) return bad("spool_gain", k.spool_gain, "must be positive");
  if (!non_negative(p.tank_pressure)) {
    return bad("tank_pressure", p.tank_pressure, "an absolute pressure must be >= 0");
  }
  if (!(std::isfinite(p.supply_pressure) && p.supply_pressure > p.tank_pressure)) {
    return bad("supply_pressure", p.supply_pressure, "must be above the tank pressure");
  }
  if (!positive(p.transition_pressure)) {
    return bad("transition_pressure", p.transition_pressure, "must be positive");
  }
  if (!(non_negative(p.cavitation_pressure) && p.cavitation_pressure < p.tank_pressure)) {
    return bad("cavitation_pressure", p.cavitation_pressure,
               "must be >= 0 and below the tank pressure");
  }
  if (!(std::isfinite(p.proof_pressure_factor) && p.proof_pressure_factor > 1.0)) {
    return bad("proof_pressure_factor", p.proof_pressure_factor, "must be above 1");
  }
  if (!positive(p.spool_limit_voltage)) {
    return bad("spool_limit_voltage", p.spool_limit_voltage, "the spool stroke must be positive");
  }
  if (p.spool_dynamics) {
    if (!positive(p.spool_omega)) {
      return bad("spool_omega", p.spool_omega, "the spool's natural frequency must be positive");
    }
    if (!positive(p.spool_zeta)) {
      return bad("spool_zeta", p.spool_zeta, "the spool's damping must be positive");
    }
  }
  if (!non_negative(p.coulomb_force)) return bad("coulomb_force", p.coulomb_force, "must be >= 0");
  if (!(std::isfinite(p.stribeck_force) && p.stribeck_force >= p.coulomb_force)) {
    return bad("stribeck_force", p.stribeck_force,
               "the breakaway force must be at least the Coulomb force");
  }
  if (!positive(p.stribeck_velocity)) {
    return bad("stribeck_velocity", p.stribeck_velocity, "must be positive");
  }
  if (!positive(p.tanh_velocity)) return bad("tanh_velocity", p.tanh_velocity, "must be positive");
  if (!positive(p.half_stroke)) return bad("half_stroke", p.half_stroke, "the stroke must be > 0");
  if (!non_negative(p.stop_stiffness))
    return bad("stop_stiffness", p.stop_stiffness, "must be >= 0");
  if (!non_negative(p.stop_damping)) return bad("stop_damping", p.stop_damping, "must be >= 0");
  if (!(positive(p.min_volume_fraction) && p.min_volume_fraction < 1.0)) {
    return bad("min_volume_fraction", p.min_volume_fraction, "must be in (0, 1)");
  }

  return {};
}

std::string check_integration(const ElectroHydraulicParams& p, const Q& q, double period_s) {
  const HydraulicConstants& k = p.k;
  if (!(std::isfinite(period_s) && period_s > 0.0)) {
    return bad("period", period_s, "must be positive");
  }
  if (p.substeps < 1) return bad("substeps", p.substeps, "must be at least 1");
  // The fastest modes against RK4's step h = period / substeps.
  const double h = period_s / p.substeps;
  struct Mode {
    const char* field;
    double value;
    const char* what;
    double lambda;  // 1/s
  };
  const Mode modes[] = {
      {"spool_omega", p.spool_omega, "the spool mode", p.spool_dynamics ? p.spool_omega : 0.0},
      {"stribeck_force", p.stribeck_force, "the friction slope F_s / (v_t m)",
       p.coulomb_friction ? p.stribeck_force / (p.tanh_velocity * k.mass) : 0.0},
      {"stop_stiffness", p.stop_stiffness, "the end-stop contact",
       p.end_stops ? std::max(std::sqrt(p.stop_stiffness / k.mass), p.stop_damping / k.mass) : 0.0},
      {"beta", q.beta, "the hydraulic mode sqrt(4 beta A^2 / (V m))",
       std::sqrt(4.0 * q.beta * k.area * k.area / (k.volume * k.mass))},
      {"ktp", q.ktp, "the leakage pole 4 beta ktp / V", 4.0 * q.beta * q.ktp / k.volume},
  };
  for (const Mode& m : modes) {
    if (m.lambda * h > kRk4StabilityBound) {
      char why[240];
      std::snprintf(why, sizeof why,
                    "%s (%.4g 1/s) is too fast for RK4 with %d sub-steps per %.4g s period "
                    "(|lambda| h = %.3g > %.2g): use at least %d sub-steps",
                    m.what, m.lambda, p.substeps, period_s, m.lambda * h, kRk4StabilityBound,
                    substeps_for(m.lambda, period_s));
      return bad(m.field, m.value, why);
    }
  }
  return {};
}

NonlinearActuatorPlant::NonlinearActuatorPlant(const Q& q, const SineDisturbance& w,
                                               double period_s, const ElectroHydraulicParams& p)
    : p_(p), q_(q), w_(w), t_s_(period_s) {
  std::string why = check_physical(p, q);
  if (why.empty()) why = check_integration(p, q, period_s);
  if (!why.empty()) throw std::invalid_argument("nonlinear plant: " + why);
  h_ = t_s_ / p.substeps;
  k_orifice_ =
      q.kf / orifice_root(0.5 * (p.supply_pressure - p.tank_pressure), p.transition_pressure);
  reset(operating_point());
}

S NonlinearActuatorPlant::operating_point() const {
  const double pm = 0.5 * (p_.supply_pressure + p_.tank_pressure);
  return {0.0, 0.0, pm, pm, 0.0, 0.0};
}

void NonlinearActuatorPlant::reset(const S& s) {
  s_ = s;
  k_ = 0;
  fault_.clear();
  in_contact_ = p_.end_stops && std::fabs(s.x_p) > p_.half_stroke;
  ext_ = ActuatorExtremes{};
  ext_.p1_min = ext_.p1_max = s.p1;
  ext_.p2_min = ext_.p2_max = s.p2;
}

double NonlinearActuatorPlant::opening(const S& s, double u) const {
  const double x = p_.spool_dynamics ? s.x_v : p_.k.spool_gain * u;
  if (!p_.spool_stroke_limit) return x;
  const double lim = p_.k.spool_gain * p_.spool_limit_voltage;
  return std::clamp(x, -lim, lim);
}

S NonlinearActuatorPlant::derivative(const S& s, double u, double f_l) const {
  const HydraulicConstants& k = p_.k;
  // Within an RK4 stage a pressure may dip below the clamp before the projection: the flows
  // and the force see the clamped value, as the physical chamber would.
  const double p1 = p_.cavitation ? std::max(s.p1, p_.cavitation_pressure) : s.p1;
  const double p2 = p_.cavitation ? std::max(s.p2, p_.cavitation_pressure) : s.p2;
  const double xv = opening(s, u);

  // Valve flows into chamber 1 (q1) and chamber 2 (q2). Critically centred: x_v > 0 opens
  // supply -> 1 and 2 -> tank, x_v < 0 supply -> 2 and 1 -> tank.
  double q1, q2;
  if (p_.turbulent_orifice) {
    const double pos = std::max(xv, 0.0), neg = std::max(-xv, 0.0);
    const double ptr = p_.transition_pressure, ps = p_.supply_pressure, pt = p_.tank_pressure;
    // Only the two edges the spool opens are evaluated (the closed ones are multiplied by an
    // exact zero): half the roots, the same flows.
    const double r1s = pos > 0.0 ? orifice_root(ps - p1, ptr) : 0.0;
    const double r1t = neg > 0.0 ? orifice_root(p1 - pt, ptr) : 0.0;
    const double r2s = neg > 0.0 ? orifice_root(ps - p2, ptr) : 0.0;
    const double r2t = pos > 0.0 ? orifice_root(p2 - pt, ptr) : 0.0;
    q1 = k_orifice_ * (pos * r1s - neg * r1t);
    q2 = k_orifice_ * (neg * r2s - pos * r2t);
  } else {
    q1 = q_.kf * xv;
    q2 = -q_.kf * xv;
  }
  const double pl = p1 - p2;
  const double q_leak = q_.ktp * pl;  // cross-port leakage, 1 -> 2

  const double half = 0.5 * k.volume, v_min = p_.min_volume_fraction * half;
  const double dv = p_.variable_volumes ? k.area * s.x_p : 0.0;
  const double v1 = std::max(half + dv, v_min), v2 = std::max(half - dv, v_min);

  S d;
  d.x_p = s.v_p;
  d.p1 = q_.beta / v1 * (q1 - k.area * s.v_p - q_leak);
  d.p2 = q_.beta / v2 * (q2 + k.area * s.v_p + q_leak);
  if (p_.cavitation) {
    if (s.p1 <= p_.cavitation_pressure && d.p1 < 0.0) d.p1 = 0.0;
    if (s.p2 <= p_.cavitation_pressure && d.p2 < 0.0) d.p2 = 0.0;
  }

  double force = k.area * pl - k.damping * s.v_p - f_l;
  if (p_.coulomb_friction) {
    const double r = s.v_p / p_.stribeck_velocity;
    force -= (p_.coulomb_force + (p_.stribeck_force - p_.coulomb_force) * std::exp(-r * r)) *
             smooth_sign(s.v_p / p_.tanh_velocity);
  }
  if (p_.end_stops) {
    // Only pushes: the contact force is clipped at zero while the piston leaves the stop fast.
    if (const double pen = s.x_p - p_.half_stroke; pen > 0.0) {
      force -= std::max(p_.stop_stiffness * pen + p_.stop_damping * s.v_p, 0.0);
    } else if (const double pen2 = -p_.half_stroke - s.x_p; pen2 > 0.0) {
      force += std::max(p_.stop_stiffness * pen2 - p_.stop_damping * s.v_p, 0.0);
    }
  }
  d.v_p = force / k.mass;

  if (p_.spool_dynamics) {
    const double w = p_.spool_omega;
    d.x_v = s.w_v;
    d.w_v = w * w * (k.spool_gain * u - s.x_v) - 2.0 * p_.spool_zeta * w * s.w_v;
  } else {
    d.x_v = d.w_v = 0.0;
  }
  return d;
}

// The hard constraints after a sub-step: the spool stops at its stroke (an inelastic stop),
// a chamber pressure at the cavitation clamp.
void NonlinearActuatorPlant::project(S& s) const {
  if (p_.cavitation) {
    s.p1 = std::max(s.p1, p_.cavitation_pressure);
    s.p2 = std::max(s.p2, p_.cavitation_pressure);
  }
  if (p_.spool_dynamics && p_.spool_stroke_limit) {
    const double lim = p_.k.spool_gain * p_.spool_limit_voltage;
    if (s.x_v >= lim) {
      s.x_v = lim;
      s.w_v = std::min(s.w_v, 0.0);
    } else if (s.x_v <= -lim) {
      s.x_v = -lim;
      s.w_v = std::max(s.w_v, 0.0);
    }
  }
}

void NonlinearActuatorPlant::observe(double u) {
  ext_.p1_min = std::min(ext_.p1_min, s_.p1);
  ext_.p1_max = std::max(ext_.p1_max, s_.p1);
  ext_.p2_min = std::min(ext_.p2_min, s_.p2);
  ext_.p2_max = std::max(ext_.p2_max, s_.p2);
  if (p_.spool_stroke_limit) {
    const double lim = p_.k.spool_gain * p_.spool_limit_voltage;
    const double x = p_.spool_dynamics ? s_.x_v : p_.k.spool_gain * u;
    if (std::fabs(x) >= lim) ext_.spool_limit_s += h_;
  }
  if (p_.cavitation && (s_.p1 <= p_.cavitation_pressure || s_.p2 <= p_.cavitation_pressure)) {
    ext_.cavitation_s += h_;
  }
  if (p_.end_stops) {
    const bool contact = std::fabs(s_.x_p) > p_.half_stroke;
    if (contact && !in_contact_) ++ext_.end_stop_contacts;
    in_contact_ = contact;
  }
}

void NonlinearActuatorPlant::step(double u) {
  if (!fault_.empty()) return;  // stopped: the state stays where it left the physical range
  const int n = p_.substeps;
  // Stage times from the step counter (no accumulated rounding over a long run); a sub-step's
  // end time is the next one's start, so the disturbance there is evaluated once for both.
  auto time_at = [&](int j) {
    return (static_cast<double>(k_) + static_cast<double>(j) / n) * t_s_;
  };
  double f1 = w_.at(time_at(0));
  for (int j = 0; j < n; ++j) {
    const double t0 = time_at(j);
    const double f0 = f1, fm = w_.at(t0 + 0.5 * h_);
    f1 = w_.at(time_at(j + 1));
    const S k1 = derivative(s_, u, f0);
    const S k2 = derivative(axpy(s_, k1, 0.5 * h_), u, fm);
    const S k3 = derivative(axpy(s_, k2, 0.5 * h_), u, fm);
    const S k4 = derivative(axpy(s_, k3, h_), u, f1);
    const double c = h_ / 6.0;
    s_.x_p += c * (k1.x_p + 2.0 * (k2.x_p + k3.x_p) + k4.x_p);
    s_.v_p += c * (k1.v_p + 2.0 * (k2.v_p + k3.v_p) + k4.v_p);
    s_.p1 += c * (k1.p1 + 2.0 * (k2.p1 + k3.p1) + k4.p1);
    s_.p2 += c * (k1.p2 + 2.0 * (k2.p2 + k3.p2) + k4.p2);
    s_.x_v += c * (k1.x_v + 2.0 * (k2.x_v + k3.x_v) + k4.x_v);
    s_.w_v += c * (k1.w_v + 2.0 * (k2.w_v + k3.w_v) + k4.w_v);
    project(s_);
    observe(u);
  }
  ++k_;
  check_range();
}

void NonlinearActuatorPlant::check_range() {
  const double limit = p_.proof_pressure_factor * p_.supply_pressure;
  const double v[] = {s_.x_p, s_.v_p, s_.p1, s_.p2, s_.x_v, s_.w_v};
  const char* names[] = {"x_p", "v_p", "P_1", "P_2", "x_v", "x_v'"};
  char why[240];
  for (int i = 0; i < 6; ++i) {
    if (!std::isfinite(v[i])) {
      std::snprintf(why, sizeof why, "state %s is not finite (%g) at t = %.6f s", names[i], v[i],
                    time());
      fault_ = why;
      return;
    }
  }
  const int side = s_.p1 > limit ? 1 : (s_.p2 > limit ? 2 : 0);
  if (side != 0) {
    std::snprintf(why, sizeof why,
                  "chamber %d pressure %.4g Pa is above %.2g x the supply pressure (%.4g Pa) at "
                  "t = %.6f s",
                  side, side == 1 ? s_.p1 : s_.p2, p_.proof_pressure_factor, p_.supply_pressure,
                  time());
    fault_ = why;
  }
}

Linearisation linearise(const Q& q, const ElectroHydraulicParams& params) {
  ElectroHydraulicParams p = params;
  p.spool_dynamics = false;
  p.coulomb_friction = false;
  p.substeps = 1000;  // never integrated: only so that the RK4 step check cannot refuse a q
  const NonlinearActuatorPlant plant(q, SineDisturbance{0.0, 0.0, 0.0}, 1e-3, p);
  const S op = plant.operating_point();
  const double pm = op.p1;
  // f(x, u, w) in the load-pressure form: P_1 = pm + P_L / 2, P_2 = pm - P_L / 2.
  auto f = [&](const Eigen::Vector3d& x, double u, double w) {
    const S s{x(0), x(1), pm + 0.5 * x(2), pm - 0.5 * x(2), 0.0, 0.0};
    const S d = plant.derivative(s, u, w);
    return Eigen::Vector3d(d.x_p, d.v_p, d.p1 - d.p2);
  };
  // Steps small against the nonlinearities' scales (spool stroke, the volumes' A x against
  // V / 2, the mean pressure) and large against double rounding of the states.
  const Eigen::Vector3d dx(1e-6, 1e-6, 1e2);
  const double du = 1e-3, dw = 1.0;
  Linearisation l;
  for (int j = 0; j < 3; ++j) {
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    e(j) = dx(j);
    l.a.col(j) = (f(e, 0.0, 0.0) - f(-e, 0.0, 0.0)) / (2.0 * dx(j));
  }
  const Eigen::Vector3d z = Eigen::Vector3d::Zero();
  l.b = (f(z, du, 0.0) - f(z, -du, 0.0)) / (2.0 * du);
  l.d = (f(z, 0.0, dw) - f(z, 0.0, -dw)) / (2.0 * dw);
  return l;
}

}  // namespace imptrack::model
