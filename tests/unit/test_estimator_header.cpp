// The generated observer header of the shipped design (hydraulic_observer_1khz_estimator.hpp):
// its fixed-point section is the conversion of its double coefficients on the controller
// header's scaling, and the fixed-point estimator follows the double one over a closed-loop run.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "imptrack/controller.hpp"
#include "imptrack/estimator.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/linear.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"
#include "imptrack/params/hydraulic_observer_1khz.hpp"
#include "imptrack/params/hydraulic_observer_1khz_estimator.hpp"
#include "imptrack/scaling.hpp"

namespace imptrack {
namespace {

namespace hp = params::hydraulic_observer_1khz;  // the observer set's controller
namespace he = params::hydraulic_observer_1khz_estimator;
constexpr std::size_t kN = he::kN, kP = he::kP, kM = he::kM;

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

TEST(EstimatorHeader, FixedIsTheConversionOfDoubleOnTheControllerScaling) {
  static_assert(std::is_same_v<he::FixedValue, hp::FixedValue>);
  for (std::size_t i = 0; i < kN; ++i) EXPECT_EQ(he::kFixedScaling.x[i], hp::kFixedScaling.x[i]);
  for (std::size_t j = 0; j < kP; ++j)
    EXPECT_EQ(he::kFixedScaling.y[j], hp::kFixedScaling.x[he::kMeasured[j]]);
  EXPECT_EQ(he::kFixedScaling.u, hp::kFixedScaling.u);
  const auto c = convert_estimator_params<he::FixedCoef>(he::kDouble, he::kFixedScaling);
  for (std::size_t i = 0; i < kM; ++i) {
    for (std::size_t k = 0; k < kM; ++k) EXPECT_EQ(c.fe[i][k].raw(), he::kFixed.fe[i][k].raw());
    for (std::size_t j = 0; j < kP; ++j) EXPECT_EQ(c.ge[i][j].raw(), he::kFixed.ge[i][j].raw());
    EXPECT_EQ(c.he[i].raw(), he::kFixed.he[i].raw());
  }
  for (std::size_t i = 0; i < kN; ++i) {
    for (std::size_t k = 0; k < kM; ++k) EXPECT_EQ(c.ce[i][k].raw(), he::kFixed.ce[i][k].raw());
    for (std::size_t j = 0; j < kP; ++j) EXPECT_EQ(c.de[i][j].raw(), he::kFixed.de[i][j].raw());
  }
  StateEstimator<he::FixedValue, he::FixedCoef, kN, kP, kM> e;
  EXPECT_EQ((decltype(e)::create(he::kFixed, e)), ParamCheck::kOk);
}

// The double loop (nominal linear plant, exact ZOH at 1 kHz, one-sample command delay, the
// paper's sine reference and our 1000 N load) for 60 s; the fixed-point and float estimators are
// fed the same measured signals and held commands. Their estimate of every state stays within
// the stated tolerance of the double one.
TEST(EstimatorHeader, FixedAndFloatFollowTheDoubleEstimatorOverARun) {
  const model::StateSpace ss = model::hydraulic_model(model::kQNominal);
  Eigen::Matrix<double, 3, 2> bw;
  bw << ss.b, ss.d;
  const model::Discrete d = model::zoh(ss.a, bw, 1.0 / he::kRateHz);
  Controller<double, double, 3, 2> ctrl;
  ASSERT_EQ((Controller<double, double, 3, 2>::create(hp::kDouble, ctrl)), ParamCheck::kOk);
  StateEstimator<double, double, kN, kP, kM> ed;
  StateEstimator<float, float, kN, kP, kM> ef;
  StateEstimator<he::FixedValue, he::FixedCoef, kN, kP, kM> ex;
  ASSERT_EQ((decltype(ed)::create(he::kDouble, ed)), ParamCheck::kOk);
  ASSERT_EQ((decltype(ef)::create(he::kFloat, ef)), ParamCheck::kOk);
  ASSERT_EQ((decltype(ex)::create(he::kFixed, ex)), ParamCheck::kOk);
  const double x0[3] = {0, 0, 0};
  ctrl.enable(x0, 0.0);
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  double u_held = 0.0;
  double worst_fix[3] = {0, 0, 0}, worst_flt[3] = {0, 0, 0};
  const long steps = std::lround(60.0 * he::kRateHz);
  for (long k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) / he::kRateHz;
    double y[kP];
    float yf[kP];
    he::FixedValue yx[kP];
    for (std::size_t j = 0; j < kP; ++j) {
      y[j] = x(static_cast<Eigen::Index>(he::kMeasured[j]));
      yf[j] = static_cast<float>(y[j]);
      yx[j] = from_double<he::FixedValue>(y[j] / he::kFixedScaling.y[j]);
    }
    double xh[kN];
    float xf[kN];
    he::FixedValue xx[kN];
    ed.estimate(y, xh);
    ef.estimate(yf, xf);
    ex.estimate(yx, xx);
    for (std::size_t i = 0; i < kN; ++i) {
      const double fx = to_double(xx[i]) * he::kFixedScaling.x[i];
      worst_fix[i] = std::max(worst_fix[i], std::abs(fx - xh[i]));
      worst_flt[i] = std::max(worst_flt[i], std::abs(static_cast<double>(xf[i]) - xh[i]));
    }
    const auto out = ctrl.step(xh, x(0), 0.02 * std::sin(0.2 * t));
    ed.advance(y, u_held);
    ef.advance(yf, static_cast<float>(u_held));
    ex.advance(yx, from_double<he::FixedValue>(u_held / he::kFixedScaling.u));
    Eigen::Vector2d in(u_held, 1000.0 * std::sin(0.2 * t));
    x = d.ad * x + d.bd * in;
    u_held = out.u;
  }
  std::printf(
      "max |estimate - double| over 60 s: fixed %.3g m, %.3g m/s, %.3g Pa; float %.3g m, "
      "%.3g m/s, %.3g Pa\n",
      worst_fix[0], worst_fix[1], worst_fix[2], worst_flt[0], worst_flt[1], worst_flt[2]);
  // The measured channels pass through: the value format's resolution.
  EXPECT_LE(worst_fix[0], he::kFixedScaling.x[0] * std::ldexp(1.0, -25));
  EXPECT_LE(worst_fix[2], he::kFixedScaling.x[2] * std::ldexp(1.0, -25));
  // The estimated velocity: fixed point within 1e-5 m/s (1e-5 of its assumed range, 1 m/s).
  EXPECT_LE(worst_fix[1], 1e-5);
  EXPECT_LE(worst_flt[1], 2e-5);   // float: 24-bit mantissa on the same signals
  EXPECT_GT(std::abs(x(0)), 0.0);  // the loop moved
}

}  // namespace
}  // namespace imptrack
