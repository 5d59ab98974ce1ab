// The controller core in double against an independent Eigen implementation of the same
// difference equations (written from the paper's eq. 13 and the anti-windup rule, not from the
// core's code), over many random steps.
#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "imptrack/controller.hpp"
#include "imptrack/model/controller_design.hpp"

namespace imptrack {
namespace {

// Relative difference measured against the magnitude of the computation that produced the
// value: |a - b| / scale with scale = sum |c_i| |v_i| over the dot product's terms (for u) or
// the state's infinity norm (for x_c). Two correct implementations that sum in different orders
// (Eigen vectorises) differ by a few ulps of that scale, not of a result that cancels to ~0.
double rel_diff(double a, double b, double scale) {
  return std::abs(a - b) / std::max(scale, 1e-300);
}

template <std::size_t N, std::size_t R>
struct EigenReference {
  Eigen::Matrix<double, R, R> phi;
  Eigen::Matrix<double, R, 1> gamma;
  Eigen::Matrix<double, 1, R> cc;
  Eigen::Matrix<double, 1, N> f2;
  double u_min, u_max;
  Eigen::Matrix<double, R, 1> xc = Eigen::Matrix<double, R, 1>::Zero();

  explicit EigenReference(const ControllerParams<double, double, N, R>& p)
      : u_min(p.u_min), u_max(p.u_max) {
    for (std::size_t i = 0; i < R; ++i) {
      for (std::size_t j = 0; j < R; ++j) phi(i, j) = p.phi[i][j];
      gamma(i) = p.gamma[i];
      cc(i) = p.c_c[i];
    }
    for (std::size_t j = 0; j < N; ++j) f2(j) = p.f2[j];
  }

  double u_scale = 0.0;  // sum of |terms| of the last u

  double step(const Eigen::Matrix<double, N, 1>& x, double y, double yr) {
    u_scale =
        cc.cwiseAbs().dot(xc.cwiseAbs().transpose()) + f2.cwiseAbs().dot(x.cwiseAbs().transpose());
    const double v = cc * xc;
    const double u_lin = v + f2 * x;
    const double u = std::clamp(u_lin, u_min, u_max);
    const Eigen::Matrix<double, R, 1> next = phi * xc + gamma * (y - yr);
    const double v_next = cc * next;
    const bool deepen = (u_lin > u_max && v_next > v) || (u_lin < u_min && v_next < v);
    if (!deepen) xc = next;
    return u;
  }
};

template <std::size_t N, std::size_t R>
void compare_over_random_steps(const ControllerParams<double, double, N, R>& p, int steps,
                               double input_scale, std::mt19937_64& rng, int* saturated_steps) {
  using Ctrl = Controller<double, double, N, R>;
  Ctrl c;
  ASSERT_EQ(Ctrl::create(p, c), ParamCheck::kOk);
  const double x0[N] = {};
  c.enable(x0, 0.0);
  EigenReference<N, R> ref(p);

  std::normal_distribution<double> g(0.0, input_scale);
  double worst_u = 0.0;
  double worst_x = 0.0;
  *saturated_steps = 0;
  for (int k = 0; k < steps; ++k) {
    double x[N];
    Eigen::Matrix<double, N, 1> xe;
    for (std::size_t j = 0; j < N; ++j) xe(j) = x[j] = g(rng);
    const double y = x[0];
    const double yr = g(rng);
    const auto out = c.step(x, y, yr);
    const double u_ref = ref.step(xe, y, yr);
    if (out.saturated) ++*saturated_steps;
    if (!out.saturated) worst_u = std::max(worst_u, rel_diff(out.u, u_ref, ref.u_scale));
    if (out.saturated) {
      EXPECT_EQ(out.u, u_ref);  // both at the same limit
    }
    const double x_scale = ref.xc.cwiseAbs().maxCoeff();
    for (std::size_t i = 0; i < R; ++i) {
      worst_x = std::max(worst_x, rel_diff(c.state()[i], ref.xc(i), x_scale));
    }
  }
  EXPECT_LE(worst_u, 1e-12);
  EXPECT_LE(worst_x, 1e-12);
  ::testing::Test::RecordProperty("max_rel_diff_u", std::to_string(worst_u));
  ::testing::Test::RecordProperty("max_rel_diff_xc", std::to_string(worst_x));
  std::printf("max relative difference: u %.3e, x_c %.3e\n", worst_u, worst_x);
}

// Random parameters: a contractive Phi (spectral norm 0.99) so the states stay bounded under
// random excitation and rounding differences are not amplified more than 1 / (1 - 0.99) times.
template <std::size_t N, std::size_t R>
ControllerParams<double, double, N, R> random_params(std::mt19937_64& rng, double u_limit) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Matrix<double, R, R> m;
  for (std::size_t i = 0; i < R; ++i)
    for (std::size_t j = 0; j < R; ++j) m(i, j) = g(rng);
  const double norm = m.operatorNorm();
  m *= 0.99 / norm;
  ControllerParams<double, double, N, R> p{};
  for (std::size_t i = 0; i < R; ++i) {
    for (std::size_t j = 0; j < R; ++j) p.phi[i][j] = m(i, j);
    p.gamma[i] = g(rng);
    p.c_c[i] = g(rng);
  }
  for (std::size_t j = 0; j < N; ++j) p.f2[j] = g(rng);
  p.u_min = -u_limit;
  p.u_max = u_limit;
  return p;
}

TEST(ControllerVsEigen, RandomParametersWithinOneInTenToTheTwelve) {
  std::mt19937_64 rng(20261212);
  int saturated = 0;
  compare_over_random_steps<3, 2>(random_params<3, 2>(rng, 1e9), 20000, 1.0, rng, &saturated);
  EXPECT_EQ(saturated, 0);
}

TEST(ControllerVsEigen, RandomParametersWithSaturationAndAntiWindup) {
  std::mt19937_64 rng(7);
  int saturated = 0;
  compare_over_random_steps<3, 2>(random_params<3, 2>(rng, 2.0), 20000, 1.0, rng, &saturated);
  // The limits must really be exercised for this test to mean anything.
  EXPECT_GT(saturated, 1000);
  EXPECT_LT(saturated, 19000);
}

TEST(ControllerVsEigen, OtherOrdersAreTheSameCodePath) {
  std::mt19937_64 rng(11);
  int saturated = 0;
  compare_over_random_steps<1, 1>(random_params<1, 1>(rng, 3.0), 10000, 1.0, rng, &saturated);
  compare_over_random_steps<4, 3>(random_params<4, 3>(rng, 3.0), 10000, 1.0, rng, &saturated);
  compare_over_random_steps<2, 5>(random_params<2, 5>(rng, 1e9), 10000, 1.0, rng, &saturated);
}

TEST(ControllerVsEigen, PaperGainsDiscretisedAt1kHz) {
  // The paper's compensator for y_r = 0.02 sin(0.2 t) (d = (0, 0.04)), discretised by ZOH.
  Eigen::VectorXd d(2), f1(2), f2(3);
  d << 0.0, 0.04;
  f1 << -1428.57, -714.286;
  f2 << -357.143, -17.1429, -8.57143e-6;
  const auto p = model::discrete_params<3, 2>(d, f1, f2, 1e-3, 10.0);
  std::mt19937_64 rng(3);
  int saturated = 0;
  // Position-sized inputs (1 cm): the pressure channel sees them too, which is harmless here.
  compare_over_random_steps<3, 2>(p, 10000, 0.01, rng, &saturated);
}

}  // namespace
}  // namespace imptrack
