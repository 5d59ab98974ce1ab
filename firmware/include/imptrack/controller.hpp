// The discrete internal-model tracking controller (paper eq. 13, discretised by zero-order hold):
//
//   e[k]      = y[k] - y_r[k]
//   v[k]      = c_c x_c[k]
//   u[k]      = sat(v[k] + f_2 x[k], u_min, u_max)
//   x_c[k+1]  = Phi x_c[k] + Gamma e[k]          (held while saturated, see anti-windup)
//
// Generic at compile time in the plant order N, the reference-model order R and the scalar types
// (double, float, or Fixed<QV> signals with Fixed<QC> coefficients): float and fixed point are
// two instantiations of one code path. A value type: no I/O, no clock, no allocation, no
// exceptions, no virtual dispatch.
//
// Anti-windup: conditional integration (clamping). While u is saturated, the internal-model
// update is skipped whenever it would move v further in the saturated direction; updates that
// pull v back toward the linear range still run. Why this scheme: the internal model of a
// sinusoid is marginally stable (an undamped oscillator), so back-calculation would add a
// tuning gain that feeds the saturation error into an oscillator and shifts its dynamics;
// clamping needs no extra parameter, leaves the linear behaviour (and so the certified design)
// untouched, and keeps x_c bounded while the actuator is at its limit.
//
// Bumpless start: enable(x, u_applied) initialises x_c so that the first command equals the
// command the actuator is already receiving (the null command 0 V after a safe state), i.e.
// c_c x_c + f_2 x = u_applied. While disabled, step() outputs the null command and freezes x_c.
#pragma once

#include <cstddef>

#include "imptrack/arith.hpp"
#include "imptrack/param_check.hpp"

namespace imptrack {

// One plain struct of parameters; the design tool generates instances of it.
template <typename Value, typename Coef, std::size_t N, std::size_t R>
struct ControllerParams {
  static_assert(N >= 1 && R >= 1, "plant order N and reference-model order R must be >= 1");
  Coef phi[R][R];  // exp(A_c T)
  Coef gamma[R];   // int_0^T exp(A_c s) ds b_c
  Coef c_c[R];     // compensator output row (paper: [1 0 ... 0])
  Coef f2[N];      // plant-state feedback
  Value u_min;     // command limits; the null command 0 must lie inside
  Value u_max;
};

template <typename Value, typename Coef, std::size_t N, std::size_t R>
class Controller {
 public:
  using Params = ControllerParams<Value, Coef, N, R>;
  using A = Arith<Value, Coef>;
  static constexpr std::size_t kPlantOrder = N;
  static constexpr std::size_t kModelOrder = R;

  struct Output {
    Value u;         // saturated command
    Value v;         // internal-model contribution c_c x_c[k]
    bool saturated;  // u was clipped to a limit this step
    bool held;       // the internal-model update was skipped (anti-windup)
  };

  // Validates the parameters once; on success `out` holds a reset, disabled controller.
  // @retval kOk                    accepted
  // @retval kNonFiniteCoefficient  a coefficient is NaN or infinite
  // @retval kNonFiniteLimit        a limit is NaN or infinite
  // @retval kInvertedLimits        u_min >= u_max or 0 outside [u_min, u_max]
  // @retval kZeroOutputMatrix      c_c is zero
  [[nodiscard]] static constexpr ParamCheck create(const Params& p, Controller& out) noexcept {
    for (std::size_t i = 0; i < R; ++i) {
      for (std::size_t j = 0; j < R; ++j) {
        if (!coef_is_finite(p.phi[i][j])) return ParamCheck::kNonFiniteCoefficient;
      }
      if (!coef_is_finite(p.gamma[i]) || !coef_is_finite(p.c_c[i])) {
        return ParamCheck::kNonFiniteCoefficient;
      }
    }
    for (std::size_t j = 0; j < N; ++j) {
      if (!coef_is_finite(p.f2[j])) return ParamCheck::kNonFiniteCoefficient;
    }
    if (!A::is_finite(p.u_min) || !A::is_finite(p.u_max)) return ParamCheck::kNonFiniteLimit;
    if (!(p.u_min < p.u_max) || p.u_min > Value{} || p.u_max < Value{}) {
      return ParamCheck::kInvertedLimits;
    }
    std::size_t pivot = 0;
    for (std::size_t i = 1; i < R; ++i) {
      if (abs_(p.c_c[i]) > abs_(p.c_c[pivot])) pivot = i;
    }
    if (p.c_c[pivot] == Coef{}) return ParamCheck::kZeroOutputMatrix;
    out = Controller(p, pivot);
    return ParamCheck::kOk;
  }

  constexpr Controller() noexcept = default;

  // One control step. Execution context: the periodic control task (or its ISR), once per
  // sample; bounded time, R*(R+1) + R + N multiply-accumulates, no branches on data except the
  // saturation tests. Inputs are trusted here: decoding and plausibility are the supervisor's
  // job, and it never calls step() with data it rejected.
  constexpr Output step(const Value (&x)[N], Value y, Value y_r) noexcept {
    if (!enabled_) return Output{Value{}, Value{}, false, true};

    typename A::Acc v_acc = A::zero();
    for (std::size_t i = 0; i < R; ++i) v_acc = A::mac(v_acc, p_.c_c[i], xc_[i]);
    typename A::Acc u_acc = v_acc;
    for (std::size_t j = 0; j < N; ++j) u_acc = A::mac(u_acc, p_.f2[j], x[j]);
    const Value v = A::round(v_acc);
    const Value u_lin = A::round(u_acc);

    Output out{u_lin, v, false, false};
    int sat_dir = 0;
    if (u_lin > p_.u_max) {
      out.u = p_.u_max;
      sat_dir = 1;
    } else if (u_lin < p_.u_min) {
      out.u = p_.u_min;
      sat_dir = -1;
    }
    out.saturated = sat_dir != 0;

    const Value e = y - y_r;
    Value next[R];
    for (std::size_t i = 0; i < R; ++i) {
      typename A::Acc acc = A::zero();
      for (std::size_t j = 0; j < R; ++j) acc = A::mac(acc, p_.phi[i][j], xc_[j]);
      acc = A::mac(acc, p_.gamma[i], e);
      next[i] = A::round(acc);
    }
    if (sat_dir != 0) {
      typename A::Acc v_next_acc = A::zero();
      for (std::size_t i = 0; i < R; ++i) v_next_acc = A::mac(v_next_acc, p_.c_c[i], next[i]);
      const Value v_next = A::round(v_next_acc);
      if ((sat_dir > 0 && v_next > v) || (sat_dir < 0 && v_next < v)) out.held = true;
    }
    if (!out.held) {
      for (std::size_t i = 0; i < R; ++i) xc_[i] = next[i];
    }
    return out;
  }

  // Starts control bumplessly: the next step() returns u_applied (for x unchanged), which is the
  // command the actuator currently holds. Execution context: the supervisor, between steps.
  constexpr void enable(const Value (&x)[N], Value u_applied) noexcept {
    typename A::Acc fx = A::zero();
    for (std::size_t j = 0; j < N; ++j) fx = A::mac(fx, p_.f2[j], x[j]);
    const Value v_target = u_applied - A::round(fx);
    for (std::size_t i = 0; i < R; ++i) xc_[i] = Value{};
    xc_[pivot_] = div_(v_target, p_.c_c[pivot_]);
    enabled_ = true;
  }

  // Safe state: the null command from the next step on, internal model frozen where it is.
  constexpr void disable() noexcept { enabled_ = false; }

  // Clears the internal model and disables; enable() restarts bumplessly.
  constexpr void reset() noexcept {
    for (std::size_t i = 0; i < R; ++i) xc_[i] = Value{};
    enabled_ = false;
  }

  [[nodiscard]] constexpr bool enabled() const noexcept { return enabled_; }
  [[nodiscard]] constexpr const Value (&state() const noexcept)[R] { return xc_; }
  [[nodiscard]] constexpr const Params& params() const noexcept { return p_; }

 private:
  constexpr Controller(const Params& p, std::size_t pivot) noexcept : p_(p), pivot_(pivot) {}

  template <typename T>
  static constexpr T abs_(T v) noexcept {
    return v < T{} ? -v : v;
  }

  // Value / Coef for the bumpless start (not on the per-step path).
  static constexpr Value div_(Value num, Coef den) noexcept {
    if constexpr (is_fixed_v<Value>) {
      return div<Value::frac_bits>(num, den);
    } else {
      return num / den;
    }
  }

  Params p_{};
  Value xc_[R]{};
  std::size_t pivot_ = 0;
  bool enabled_ = false;
};

}  // namespace imptrack
