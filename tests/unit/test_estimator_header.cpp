// The generated estimator headers of the shipped design with position and load pressure, the
// observer's (hydraulic_observer_1khz_estimator.hpp) and the filtered difference's
// (hydraulic_difference_1khz_estimator.hpp), both on the observer set's controller header: the
// fixed-point section is the conversion of the double coefficients on the controller header's
// scaling, and the fixed-point and float estimators follow the double one over a closed-loop run.
// The difference's coefficients are the hand-written filter's at the spec's cutoff.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "imptrack/controller.hpp"
#include "imptrack/estimator.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/linear.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"
#include "imptrack/params/hydraulic_difference_1khz_estimator.hpp"
#include "imptrack/params/hydraulic_observer_1khz.hpp"
#include "imptrack/params/hydraulic_observer_1khz_estimator.hpp"
#include "imptrack/scaling.hpp"

namespace imptrack {
namespace {

namespace hp = params::hydraulic_observer_1khz;  // the observer set's controller
namespace he = params::hydraulic_observer_1khz_estimator;
namespace hd = params::hydraulic_difference_1khz_estimator;

// One estimator header's namespace as a type H (the checks below are the same for both).
#define IMPTRACK_ESTIMATOR_HEADER(Name, ns)                             \
  struct Name {                                                         \
    static constexpr std::size_t kN = ns::kN, kP = ns::kP, kM = ns::kM; \
    static constexpr double kRateHz = ns::kRateHz;                      \
    static constexpr const auto& kMeasured = ns::kMeasured;             \
    static constexpr const auto& kDouble = ns::kDouble;                 \
    static constexpr const auto& kFloat = ns::kFloat;                   \
    static constexpr const auto& kFixed = ns::kFixed;                   \
    static constexpr const auto& kFixedScaling = ns::kFixedScaling;     \
    using FixedValue = ns::FixedValue;                                  \
    using FixedCoef = ns::FixedCoef;                                    \
  }
IMPTRACK_ESTIMATOR_HEADER(Observer, he);
IMPTRACK_ESTIMATOR_HEADER(Difference, hd);
#undef IMPTRACK_ESTIMATOR_HEADER

// The observer set's controller is the shipped one (the same gains, hence coefficients).
TEST(EstimatorHeader, TheObserverSetsControllerIsTheShippedOne) {
  namespace sh = params::hydraulic_1khz;
  for (int i = 0; i < 5; ++i) EXPECT_EQ(hp::kGains[i], sh::kGains[i]);
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) EXPECT_EQ(hp::kDouble.phi[i][j], sh::kDouble.phi[i][j]);
    EXPECT_EQ(hp::kDouble.gamma[i], sh::kDouble.gamma[i]);
    EXPECT_EQ(hp::kFixed.gamma[i].raw(), sh::kFixed.gamma[i].raw());
  }
  for (int j = 0; j < 3; ++j) EXPECT_EQ(hp::kFixed.f2[j].raw(), sh::kFixed.f2[j].raw());
}

template <class H>
void fixed_is_the_conversion_of_double() {
  constexpr std::size_t kN = H::kN, kP = H::kP, kM = H::kM;
  static_assert(std::is_same_v<typename H::FixedValue, hp::FixedValue>);
  for (std::size_t i = 0; i < kN; ++i) EXPECT_EQ(H::kFixedScaling.x[i], hp::kFixedScaling.x[i]);
  for (std::size_t j = 0; j < kP; ++j)
    EXPECT_EQ(H::kFixedScaling.y[j], hp::kFixedScaling.x[H::kMeasured[j]]);
  EXPECT_EQ(H::kFixedScaling.u, hp::kFixedScaling.u);
  const auto c = convert_estimator_params<typename H::FixedCoef>(H::kDouble, H::kFixedScaling);
  for (std::size_t i = 0; i < kM; ++i) {
    for (std::size_t k = 0; k < kM; ++k) EXPECT_EQ(c.fe[i][k].raw(), H::kFixed.fe[i][k].raw());
    for (std::size_t j = 0; j < kP; ++j) EXPECT_EQ(c.ge[i][j].raw(), H::kFixed.ge[i][j].raw());
    EXPECT_EQ(c.he[i].raw(), H::kFixed.he[i].raw());
  }
  for (std::size_t i = 0; i < kN; ++i) {
    for (std::size_t k = 0; k < kM; ++k) EXPECT_EQ(c.ce[i][k].raw(), H::kFixed.ce[i][k].raw());
    for (std::size_t j = 0; j < kP; ++j) EXPECT_EQ(c.de[i][j].raw(), H::kFixed.de[i][j].raw());
  }
  StateEstimator<typename H::FixedValue, typename H::FixedCoef, kN, kP, kM> e;
  EXPECT_EQ((decltype(e)::create(H::kFixed, e)), ParamCheck::kOk);
}
TEST(EstimatorHeader, FixedIsTheConversionOfDoubleOnTheControllerScaling) {
  fixed_is_the_conversion_of_double<Observer>();
}
TEST(DifferenceHeader, FixedIsTheConversionOfDoubleOnTheControllerScaling) {
  fixed_is_the_conversion_of_double<Difference>();
}

// The difference header is v^[k] = a v^[k-1] + (1 - a) (x_p[k] - x_p[k-1]) / T with a =
// exp(-2 pi f_c T) at the spec's cutoff (hydraulic_observer.toml has no difference_cutoff_hz:
// the default rate / 10 = 100 Hz), w = [v^[k-1], x_p[k-1]], position and pressure passed
// through, no command input.
TEST(DifferenceHeader, IsTheFilteredDifferenceAtTheSpecsCutoff) {
  const double ts = 1.0 / hd::kRateHz, a = std::exp(-2.0 * M_PI * (hd::kRateHz / 10.0) * ts),
               beta = (1.0 - a) / ts;
  ASSERT_EQ(hd::kMeasured[0], 0u);  // x_p
  ASSERT_EQ(hd::kMeasured[1], 2u);  // P_L
  const double fe[2][2] = {{a, -beta}, {0, 0}}, ge[2][2] = {{beta, 0}, {1, 0}};
  const double ce[3][2] = {{0, 0}, {a, -beta}, {0, 0}}, de[3][2] = {{1, 0}, {beta, 0}, {0, 1}};
  for (int i = 0; i < 2; ++i) {
    for (int k = 0; k < 2; ++k) EXPECT_NEAR(hd::kDouble.fe[i][k], fe[i][k], 1e-12 * beta);
    for (int j = 0; j < 2; ++j) EXPECT_NEAR(hd::kDouble.ge[i][j], ge[i][j], 1e-12 * beta);
    EXPECT_EQ(hd::kDouble.he[i], 0.0);
  }
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 2; ++k) EXPECT_NEAR(hd::kDouble.ce[i][k], ce[i][k], 1e-12 * beta);
    for (int j = 0; j < 2; ++j) EXPECT_NEAR(hd::kDouble.de[i][j], de[i][j], 1e-12 * beta);
  }
  // the difference of a ramp x_p = c k T settles at v^ = c
  StateEstimator<double, double, 3, 2, 2> e;
  ASSERT_EQ((decltype(e)::create(hd::kDouble, e)), ParamCheck::kOk);
  double xh[3] = {0, 0, 0};
  for (int k = 0; k < 200; ++k) {
    const double y[2] = {0.01 * k * ts, 0.0};
    e.estimate(y, xh);
    e.advance(y, 0.0);
  }
  EXPECT_NEAR(xh[1], 0.01, 1e-12);
}

// The double loop (nominal linear plant, exact ZOH at 1 kHz, one-sample command delay, the
// paper's sine reference and our 1000 N load) for 60 s; the fixed-point and float estimators are
// fed the same measured signals and held commands. Their estimate of every state stays within
// the stated tolerance of the double one.
template <class H>
void fixed_and_float_follow_the_double(const char* name) {
  constexpr std::size_t kN = H::kN, kP = H::kP, kM = H::kM;
  using FV = typename H::FixedValue;
  using FC = typename H::FixedCoef;
  const model::StateSpace ss = model::hydraulic_model(model::kQNominal);
  Eigen::Matrix<double, 3, 2> bw;
  bw << ss.b, ss.d;
  const model::Discrete d = model::zoh(ss.a, bw, 1.0 / H::kRateHz);
  Controller<double, double, 3, 2> ctrl;
  ASSERT_EQ((Controller<double, double, 3, 2>::create(hp::kDouble, ctrl)), ParamCheck::kOk);
  StateEstimator<double, double, kN, kP, kM> ed;
  StateEstimator<float, float, kN, kP, kM> ef;
  StateEstimator<FV, FC, kN, kP, kM> ex;
  ASSERT_EQ((decltype(ed)::create(H::kDouble, ed)), ParamCheck::kOk);
  ASSERT_EQ((decltype(ef)::create(H::kFloat, ef)), ParamCheck::kOk);
  ASSERT_EQ((decltype(ex)::create(H::kFixed, ex)), ParamCheck::kOk);
  const double x0[3] = {0, 0, 0};
  ctrl.enable(x0, 0.0);
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  double u_held = 0.0;
  double worst_fix[3] = {0, 0, 0}, worst_flt[3] = {0, 0, 0};
  const long steps = std::lround(60.0 * H::kRateHz);
  for (long k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) / H::kRateHz;
    double y[kP];
    float yf[kP];
    FV yx[kP];
    for (std::size_t j = 0; j < kP; ++j) {
      y[j] = x(static_cast<Eigen::Index>(H::kMeasured[j]));
      yf[j] = static_cast<float>(y[j]);
      yx[j] = from_double<FV>(y[j] / H::kFixedScaling.y[j]);
    }
    double xh[kN];
    float xf[kN];
    FV xx[kN];
    ed.estimate(y, xh);
    ef.estimate(yf, xf);
    ex.estimate(yx, xx);
    for (std::size_t i = 0; i < kN; ++i) {
      const double fx = to_double(xx[i]) * H::kFixedScaling.x[i];
      worst_fix[i] = std::max(worst_fix[i], std::abs(fx - xh[i]));
      worst_flt[i] = std::max(worst_flt[i], std::abs(static_cast<double>(xf[i]) - xh[i]));
    }
    const auto out = ctrl.step(xh, x(0), 0.02 * std::sin(0.2 * t));
    ed.advance(y, u_held);
    ef.advance(yf, static_cast<float>(u_held));
    ex.advance(yx, from_double<FV>(u_held / H::kFixedScaling.u));
    Eigen::Vector2d in(u_held, 1000.0 * std::sin(0.2 * t));
    x = d.ad * x + d.bd * in;
    u_held = out.u;
  }
  std::printf(
      "%s: max |estimate - double| over 60 s: fixed %.3g m, %.3g m/s, %.3g Pa; float %.3g m, "
      "%.3g m/s, %.3g Pa\n",
      name, worst_fix[0], worst_fix[1], worst_fix[2], worst_flt[0], worst_flt[1], worst_flt[2]);
  // The measured channels pass through: the value format's resolution.
  EXPECT_LE(worst_fix[0], H::kFixedScaling.x[0] * std::ldexp(1.0, -25));
  EXPECT_LE(worst_fix[2], H::kFixedScaling.x[2] * std::ldexp(1.0, -25));
  // The estimated velocity: fixed point within 1e-5 m/s (1e-5 of its assumed range, 1 m/s).
  EXPECT_LE(worst_fix[1], 1e-5);
  EXPECT_LE(worst_flt[1], 2e-5);   // float: 24-bit mantissa on the same signals
  EXPECT_GT(std::abs(x(0)), 0.0);  // the loop moved
}
TEST(EstimatorHeader, FixedAndFloatFollowTheDoubleEstimatorOverARun) {
  fixed_and_float_follow_the_double<Observer>("observer");
}
TEST(DifferenceHeader, FixedAndFloatFollowTheDoubleEstimatorOverARun) {
  fixed_and_float_follow_the_double<Difference>("filtered difference");
}

}  // namespace
}  // namespace imptrack
