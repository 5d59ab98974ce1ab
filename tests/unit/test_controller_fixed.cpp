// Fixed point against double on the same sequences, with a derived error bound.
//
// Set-up: the double controller gets exactly the fixed-point coefficients (converted back to
// double, which is exact) and exactly the quantised inputs, so the two differ only by the
// fixed-point build's roundings. Products of int32 values are exact in the int64 accumulator
// and no accumulator or value saturates for these ranges, so each dot product carries exactly
// one rounding to nearest: at most 1/2 LSB.
//
// State error:  d[k+1] = Phi d[k] + rho[k],  |rho[k]|_inf <= 1/2 LSB
//          =>   |d[k]|_inf <= 1/2 LSB * S_k,  S_k = sum_{i<k} ||Phi^i||_inf
// Output error: u = round(c_c x_c + f_2 x) and the double computes c_c x_c + f_2 x exactly (up to
//               double rounding, ~1e-16 relative), so
//               |u_fix[k] - u_dbl[k]| <= ||c_c||_1 |d[k]|_inf + 1/2 LSB
// In output LSBs: B[k] = ||c_c||_1 / LSB_coef-free * 1/2 * S_k + 1/2, with ||c_c||_1 in value
// units (c_c multiplies the state, so the bound is in the value format's LSB). S_k is computed in
// the test from the actual Phi. One LSB of slack covers the double reference's own rounding.
#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "imptrack/controller.hpp"
#include "imptrack/fixed.hpp"
#include "imptrack/model/controller_design.hpp"
#include "imptrack/scaling.hpp"

namespace imptrack {
namespace {

using V = Fixed<24>;
using C = Fixed<29>;

template <std::size_t N, std::size_t R>
ControllerParams<double, double, N, R> back_to_double(const ControllerParams<V, C, N, R>& q) {
  ControllerParams<double, double, N, R> p{};
  for (std::size_t i = 0; i < R; ++i) {
    for (std::size_t j = 0; j < R; ++j) p.phi[i][j] = q.phi[i][j].to_double();
    p.gamma[i] = q.gamma[i].to_double();
    p.c_c[i] = q.c_c[i].to_double();
  }
  for (std::size_t j = 0; j < N; ++j) p.f2[j] = q.f2[j].to_double();
  p.u_min = q.u_min.to_double();
  p.u_max = q.u_max.to_double();
  return p;
}

struct Comparison {
  double max_err_lsb = 0.0;
  double min_margin_lsb = 1e300;  // bound minus error, smallest over the run
  double final_bound_lsb = 0.0;
};

template <std::size_t N, std::size_t R>
Comparison compare(const ControllerParams<V, C, N, R>& pq, int steps, double input_scale,
                   double error_scale, std::uint64_t seed) {
  const auto pd = back_to_double(pq);
  Controller<V, C, N, R> cf;
  Controller<double, double, N, R> cd;
  EXPECT_EQ((Controller<V, C, N, R>::create(pq, cf)), ParamCheck::kOk);
  EXPECT_EQ((Controller<double, double, N, R>::create(pd, cd)), ParamCheck::kOk);
  const V xf0[N] = {};
  const double xd0[N] = {};
  cf.enable(xf0, V{});
  cd.enable(xd0, 0.0);

  Eigen::Matrix<double, R, R> phi;
  double cc_l1 = 0.0;
  for (std::size_t i = 0; i < R; ++i) {
    for (std::size_t j = 0; j < R; ++j) phi(i, j) = pd.phi[i][j];
    cc_l1 += std::abs(pd.c_c[i]);
  }
  Eigen::Matrix<double, R, R> phi_pow = Eigen::Matrix<double, R, R>::Identity();
  double s_k = 0.0;  // sum_{i<k} ||Phi^i||_inf

  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(-input_scale, input_scale);
  std::uniform_real_distribution<double> ue(-error_scale, error_scale);
  Comparison out;
  const double lsb = V::resolution();
  for (int k = 0; k < steps; ++k) {
    V xf[N];
    double xd[N];
    for (std::size_t j = 0; j < N; ++j) {
      xf[j] = V::from_double(ux(rng));
      xd[j] = xf[j].to_double();
    }
    const V yr = V::from_double(ux(rng));
    const V y = yr + V::from_double(ue(rng));
    const auto of = cf.step(xf, y, yr);
    const auto od = cd.step(xd, y.to_double(), yr.to_double());
    EXPECT_FALSE(od.saturated);
    const double err = std::abs(of.u.to_double() - od.u) / lsb;
    const double bound = cc_l1 * 0.5 * s_k + 0.5 + 1.0;
    out.max_err_lsb = std::max(out.max_err_lsb, err);
    out.min_margin_lsb = std::min(out.min_margin_lsb, bound - err);
    out.final_bound_lsb = bound;
    s_k += phi_pow.cwiseAbs().rowwise().sum().maxCoeff();
    phi_pow = phi_pow * phi;
  }
  return out;
}

TEST(FixedVsDouble, ContractiveModelStaysWithinTheDerivedBound) {
  ControllerParams<double, double, 3, 2> p{};
  p.phi[0][0] = 0.95;
  p.phi[0][1] = 0.2;
  p.phi[1][0] = -0.2;
  p.phi[1][1] = 0.95;
  p.gamma[0] = -0.3;
  p.gamma[1] = 0.7;
  p.c_c[0] = 1.0;
  p.c_c[1] = 0.25;
  p.f2[0] = -1.5;
  p.f2[1] = 0.8;
  p.f2[2] = -2.25;
  p.u_min = -100.0;
  p.u_max = 100.0;
  const auto pq = convert_params<V, C>(p, Scaling<3, 2>::identity());
  const auto r = compare(pq, 20000, 1.0, 0.5, 1);
  std::printf("contractive: max error %.2f LSB, bound %.2f LSB\n", r.max_err_lsb,
              r.final_bound_lsb);
  EXPECT_GE(r.min_margin_lsb, 0.0);
  // A contractive Phi keeps the bound small: a handful of LSBs, not thousands.
  EXPECT_LT(r.final_bound_lsb, 40.0);
}

TEST(FixedVsDouble, HydraulicInternalModelStaysWithinTheDerivedBound) {
  // The paper's compensator at 1 kHz, in the same scaled units as the closed-loop test. The
  // internal model is marginally stable (|eig| = 1), so S_k grows linearly and so does the bound.
  Eigen::VectorXd d(2), f1(2), f2(3);
  d << 0.0, 0.04;
  f1 << -1428.57, -714.286;
  f2 << -357.143, -17.1429, -8.57143e-6;
  const auto pd = model::discrete_params<3, 2>(d, f1, f2, 1e-3, 10.0);
  Scaling<3, 2> s{};
  s.x[0] = 1.0 / 1024.0;
  s.x[1] = 1.0 / 64.0;
  s.x[2] = 65536.0;
  s.y = 1.0 / 1024.0;
  s.u = 0.25;
  s.c[0] = 0.25;
  s.c[1] = 1.0 / 16.0;
  auto pq = convert_params<V, C>(pd, s);
  pq.u_min = V::from_double(-100.0);  // no saturation in this comparison
  pq.u_max = V::from_double(100.0);
  const auto r = compare(pq, 10000, 0.05, 0.01, 2);
  std::printf("hydraulic IM: max error %.2f LSB, bound %.2f LSB\n", r.max_err_lsb,
              r.final_bound_lsb);
  EXPECT_GE(r.min_margin_lsb, 0.0);
}

}  // namespace
}  // namespace imptrack
