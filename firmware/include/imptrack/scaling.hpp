// Change of units for the controller parameters: from physical units in double to the scaled
// units and scalar type a build runs in.
//
// Each signal has a scale s with physical = s * scaled: s_x[j] for the plant state, s_y for the
// measured output and the reference (they are subtracted, so they share one scale), s_u for the
// command (and v), s_c[i] for the internal-model state. The difference equations in scaled
// units have the coefficients
//   Phi_s[i][j] = Phi[i][j] s_c[j] / s_c[i]      Gamma_s[i] = Gamma[i] s_y / s_c[i]
//   c_c,s[i]    = c_c[i] s_c[i] / s_u           f_2,s[j]   = f_2[j] s_x[j] / s_u
//   u_lim,s     = u_lim / s_u
// For float and double builds every scale is 1. For fixed point the design tool picks
// power-of-two scales by range analysis, so the change of units is exact in double and only the
// final quantisation to Fixed rounds.
//
// Host and compile-time code only: the control step never sees doubles.
#pragma once

#include <cstddef>

#include "imptrack/controller.hpp"

namespace imptrack {

template <std::size_t N, std::size_t R>
struct Scaling {
  double x[N];
  double y;
  double u;
  double c[R];

  static constexpr Scaling identity() noexcept {
    Scaling s{};
    for (auto& v : s.x) v = 1.0;
    s.y = 1.0;
    s.u = 1.0;
    for (auto& v : s.c) v = 1.0;
    return s;
  }
};

template <typename T>
constexpr T from_double(double v) noexcept {
  if constexpr (is_fixed_v<T>) {
    return T::from_double(v);
  } else {
    return static_cast<T>(v);
  }
}

template <typename T>
constexpr double to_double(T v) noexcept {
  if constexpr (is_fixed_v<T>) {
    return v.to_double();
  } else {
    return static_cast<double>(v);
  }
}

template <typename Value, typename Coef, std::size_t N, std::size_t R>
constexpr ControllerParams<Value, Coef, N, R> convert_params(
    const ControllerParams<double, double, N, R>& p, const Scaling<N, R>& s) noexcept {
  ControllerParams<Value, Coef, N, R> out{};
  for (std::size_t i = 0; i < R; ++i) {
    for (std::size_t j = 0; j < R; ++j) {
      out.phi[i][j] = from_double<Coef>(p.phi[i][j] * s.c[j] / s.c[i]);
    }
    out.gamma[i] = from_double<Coef>(p.gamma[i] * s.y / s.c[i]);
    out.c_c[i] = from_double<Coef>(p.c_c[i] * s.c[i] / s.u);
  }
  for (std::size_t j = 0; j < N; ++j) out.f2[j] = from_double<Coef>(p.f2[j] * s.x[j] / s.u);
  out.u_min = from_double<Value>(p.u_min / s.u);
  out.u_max = from_double<Value>(p.u_max / s.u);
  return out;
}

}  // namespace imptrack
