// The state estimator stage between the receiver and the controller (output feedback): from the
// measured states y[k] (P of them) and the command the valve holds over the sample, u_applied[k],
// it gives the full state estimate the controller's f_2 acts on:
//
//   x^[k]   = C_e w[k] + D_e y[k]                       (estimate(): N outputs)
//   w[k+1]  = F_e w[k] + G_e y[k] + h_e u_applied[k]    (advance(): M estimator states)
//
// One form for the estimators imptrack-design designs (tools/design/src/estimator.hpp): the
// reduced-order observer (M = number of unmeasured states; D_e passes the measured states through
// and adds the observer's correction for the others) and the filtered difference (M = 2 per
// differentiated state). u_applied is the command computed at k - 1 with a one-sample command
// delay, at k without; the caller feeds the one its bus applies.
//
// Generic at compile time in the scalar types (double, float, Fixed<QV> signals with Fixed<QC>
// coefficients through Arith, as the controller): a value type, no I/O, no allocation, no
// exceptions, no virtual dispatch. In fixed point all signals share one Value format: the
// coefficients must then be those of the scaled signals (as the controller's are).
#pragma once

#include <cstddef>

#include "imptrack/arith.hpp"
#include "imptrack/param_check.hpp"
#include "imptrack/scaling.hpp"

namespace imptrack {

template <typename Coef, std::size_t N, std::size_t P, std::size_t M>
struct EstimatorParams {
  static_assert(N >= 1 && P >= 1 && P <= N, "1 <= measured states P <= plant order N");
  static_assert(M >= 1, "an estimator has at least one state (full-state feedback needs none)");
  Coef fe[M][M];
  Coef ge[M][P];
  Coef he[M];
  Coef ce[N][M];
  Coef de[N][P];
};

template <typename Value, typename Coef, std::size_t N, std::size_t P, std::size_t M>
class StateEstimator {
 public:
  using Params = EstimatorParams<Coef, N, P, M>;
  using A = Arith<Value, Coef>;
  using ValueType = Value;
  static constexpr std::size_t kN = N, kP = P, kM = M;

  // Validates the parameters once; on success `out` holds a reset estimator (w = 0).
  // @retval kOk                    accepted
  // @retval kNonFiniteCoefficient  a coefficient is NaN or infinite
  [[nodiscard]] static constexpr ParamCheck create(const Params& p, StateEstimator& out) noexcept {
    for (std::size_t i = 0; i < M; ++i) {
      for (std::size_t j = 0; j < M; ++j) {
        if (!coef_is_finite(p.fe[i][j])) return ParamCheck::kNonFiniteCoefficient;
      }
      for (std::size_t j = 0; j < P; ++j) {
        if (!coef_is_finite(p.ge[i][j])) return ParamCheck::kNonFiniteCoefficient;
      }
      if (!coef_is_finite(p.he[i])) return ParamCheck::kNonFiniteCoefficient;
    }
    for (std::size_t i = 0; i < N; ++i) {
      for (std::size_t j = 0; j < M; ++j) {
        if (!coef_is_finite(p.ce[i][j])) return ParamCheck::kNonFiniteCoefficient;
      }
      for (std::size_t j = 0; j < P; ++j) {
        if (!coef_is_finite(p.de[i][j])) return ParamCheck::kNonFiniteCoefficient;
      }
    }
    out = StateEstimator(p);
    return ParamCheck::kOk;
  }

  constexpr StateEstimator() noexcept = default;

  // The state estimate at this sample. Execution context: the periodic control task, after the
  // receiver accepted y and before the controller's step(); N (M + P) multiply-accumulates.
  constexpr void estimate(const Value (&y)[P], Value (&x)[N]) const noexcept {
    for (std::size_t i = 0; i < N; ++i) {
      typename A::Acc acc = A::zero();
      for (std::size_t j = 0; j < M; ++j) acc = A::mac(acc, p_.ce[i][j], w_[j]);
      for (std::size_t j = 0; j < P; ++j) acc = A::mac(acc, p_.de[i][j], y[j]);
      x[i] = A::round(acc);
    }
  }

  // The estimator's update to the next sample. Execution context: the control task, once per
  // sample after estimate(), with the command the valve holds over this sample; M (M + P + 1)
  // multiply-accumulates.
  constexpr void advance(const Value (&y)[P], Value u_applied) noexcept {
    Value next[M];
    for (std::size_t i = 0; i < M; ++i) {
      typename A::Acc acc = A::zero();
      for (std::size_t j = 0; j < M; ++j) acc = A::mac(acc, p_.fe[i][j], w_[j]);
      for (std::size_t j = 0; j < P; ++j) acc = A::mac(acc, p_.ge[i][j], y[j]);
      acc = A::mac(acc, p_.he[i], u_applied);
      next[i] = A::round(acc);
    }
    for (std::size_t i = 0; i < M; ++i) w_[i] = next[i];
  }

  // w = 0. Execution context: the supervisor, between steps (e.g. before enabling control).
  constexpr void reset() noexcept {
    for (std::size_t i = 0; i < M; ++i) w_[i] = Value{};
  }

  [[nodiscard]] constexpr const Value (&state() const noexcept)[M] { return w_; }
  [[nodiscard]] constexpr const Params& params() const noexcept { return p_; }

 private:
  explicit constexpr StateEstimator(const Params& p) noexcept : p_(p) {}

  Params p_{};
  Value w_[M]{};
};

// The estimator's change of units for a fixed-point build (as Scaling for the controller):
// physical = scale * scaled, with x the controller's state scales (the estimate is the
// controller's input), y[j] = x[measured j], u the controller's command scale and w the
// estimator's own state scales. The scaled coefficients are
//   fe_s[i][k] = fe[i][k] w[k] / w[i]    ge_s[i][j] = ge[i][j] y[j] / w[i]    he_s[i] = he[i] u /
//   w[i] ce_s[i][k] = ce[i][k] w[k] / x[i]    de_s[i][j] = de[i][j] y[j] / x[i]
// Host and compile-time code only.
template <std::size_t N, std::size_t P, std::size_t M>
struct EstimatorScaling {
  double x[N];
  double y[P];
  double u;
  double w[M];

  static constexpr EstimatorScaling identity() noexcept {
    EstimatorScaling s{};
    for (auto& v : s.x) v = 1.0;
    for (auto& v : s.y) v = 1.0;
    s.u = 1.0;
    for (auto& v : s.w) v = 1.0;
    return s;
  }
};

template <typename Coef, std::size_t N, std::size_t P, std::size_t M>
constexpr EstimatorParams<Coef, N, P, M> convert_estimator_params(
    const EstimatorParams<double, N, P, M>& p, const EstimatorScaling<N, P, M>& s) noexcept {
  EstimatorParams<Coef, N, P, M> out{};
  for (std::size_t i = 0; i < M; ++i) {
    for (std::size_t k = 0; k < M; ++k)
      out.fe[i][k] = from_double<Coef>(p.fe[i][k] * s.w[k] / s.w[i]);
    for (std::size_t j = 0; j < P; ++j)
      out.ge[i][j] = from_double<Coef>(p.ge[i][j] * s.y[j] / s.w[i]);
    out.he[i] = from_double<Coef>(p.he[i] * s.u / s.w[i]);
  }
  for (std::size_t i = 0; i < N; ++i) {
    for (std::size_t k = 0; k < M; ++k)
      out.ce[i][k] = from_double<Coef>(p.ce[i][k] * s.w[k] / s.x[i]);
    for (std::size_t j = 0; j < P; ++j)
      out.de[i][j] = from_double<Coef>(p.de[i][j] * s.y[j] / s.x[i]);
  }
  return out;
}

}  // namespace imptrack
