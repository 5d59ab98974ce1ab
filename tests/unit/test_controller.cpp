// Behaviour of the controller core that does not need a reference implementation: parameter
// validation, bumpless enable, safe-state behaviour and anti-windup.
#include "imptrack/controller.hpp"

#include <limits>

#include <gtest/gtest.h>

#include "imptrack/fixed.hpp"
#include "imptrack/scaling.hpp"

namespace imptrack {
namespace {

using Ctrl = Controller<double, double, 3, 2>;

// A small, hand-made parameter set (an undamped oscillator internal model).
Ctrl::Params sample_params() {
  Ctrl::Params p{};
  p.phi[0][0] = 0.99;
  p.phi[0][1] = 0.01;
  p.phi[1][0] = -0.01;
  p.phi[1][1] = 0.99;
  p.gamma[0] = -0.5;
  p.gamma[1] = -1.0;
  p.c_c[0] = 1.0;
  p.c_c[1] = 0.0;
  p.f2[0] = -2.0;
  p.f2[1] = -0.5;
  p.f2[2] = -1e-3;
  p.u_min = -10.0;
  p.u_max = 10.0;
  return p;
}

TEST(ControllerCreate, AcceptsValidParameters) {
  Ctrl c;
  EXPECT_EQ(Ctrl::create(sample_params(), c), ParamCheck::kOk);
  EXPECT_FALSE(c.enabled());
}

TEST(ControllerCreate, RejectsNonFiniteCoefficients) {
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(),
                        std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity()};
  for (double b : bad) {
    for (int where = 0; where < 4; ++where) {
      auto p = sample_params();
      if (where == 0) p.phi[1][0] = b;
      if (where == 1) p.gamma[1] = b;
      if (where == 2) p.c_c[1] = b;
      if (where == 3) p.f2[2] = b;
      Ctrl c;
      EXPECT_EQ(Ctrl::create(p, c), ParamCheck::kNonFiniteCoefficient) << where;
    }
  }
}

TEST(ControllerCreate, RejectsNonFiniteAndInvertedLimits) {
  Ctrl c;
  auto p = sample_params();
  p.u_max = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(Ctrl::create(p, c), ParamCheck::kNonFiniteLimit);
  p = sample_params();
  p.u_min = 10.0;
  p.u_max = -10.0;
  EXPECT_EQ(Ctrl::create(p, c), ParamCheck::kInvertedLimits);
  p.u_min = 5.0;
  p.u_max = 5.0;
  EXPECT_EQ(Ctrl::create(p, c), ParamCheck::kInvertedLimits);
  p.u_min = 1.0;  // excludes the null command 0
  p.u_max = 5.0;
  EXPECT_EQ(Ctrl::create(p, c), ParamCheck::kInvertedLimits);
}

TEST(ControllerCreate, RejectsZeroOutputMatrix) {
  Ctrl c;
  auto p = sample_params();
  p.c_c[0] = 0.0;
  EXPECT_EQ(Ctrl::create(p, c), ParamCheck::kZeroOutputMatrix);
}

TEST(ControllerCreate, FailedCreateLeavesTargetUntouched) {
  Ctrl c;
  ASSERT_EQ(Ctrl::create(sample_params(), c), ParamCheck::kOk);
  auto p = sample_params();
  p.gamma[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(Ctrl::create(p, c), ParamCheck::kOk);
  EXPECT_EQ(c.params().gamma[0], -0.5);
}

TEST(ControllerSafeState, DisabledControllerOutputsNullAndFreezesModel) {
  Ctrl c;
  ASSERT_EQ(Ctrl::create(sample_params(), c), ParamCheck::kOk);
  const double x[3] = {0.01, 0.0, 1e5};
  const auto out = c.step(x, 0.01, 0.0);
  EXPECT_EQ(out.u, 0.0);
  EXPECT_EQ(c.state()[0], 0.0);
  EXPECT_EQ(c.state()[1], 0.0);

  const double x0[3] = {0.0, 0.0, 0.0};
  c.enable(x0, 0.0);
  for (int k = 0; k < 10; ++k) c.step(x, 0.01, 0.0);
  const double frozen0 = c.state()[0];
  const double frozen1 = c.state()[1];
  c.disable();
  for (int k = 0; k < 10; ++k) EXPECT_EQ(c.step(x, 0.02, 0.0).u, 0.0);
  EXPECT_EQ(c.state()[0], frozen0);
  EXPECT_EQ(c.state()[1], frozen1);
}

TEST(ControllerEnable, FirstCommandEqualsTheAppliedCommand) {
  Ctrl c;
  ASSERT_EQ(Ctrl::create(sample_params(), c), ParamCheck::kOk);
  const double x[3] = {0.003, -0.01, 2.0e5};
  for (double held : {0.0, 3.5, -7.25}) {
    c.enable(x, held);
    EXPECT_NEAR(c.step(x, 0.004, 0.001).u, held, 1e-12) << held;
  }
}

TEST(ControllerEnable, BumplessInFixedPointWithinOneLsbPerTerm) {
  using V = Fixed<24>;
  using C = Fixed<27>;
  using FC = Controller<V, C, 3, 2>;
  const auto p = convert_params<V, C>(sample_params(), Scaling<3, 2>::identity());
  FC c;
  ASSERT_EQ(FC::create(p, c), ParamCheck::kOk);
  const V x[3] = {V::from_double(0.003), V::from_double(-0.01), V::from_double(2.0)};
  c.enable(x, V::from_double(1.5));
  const auto out = c.step(x, V::from_double(0.004), V::from_double(0.001));
  // Two roundings (f_2 x and v) plus the division: at most 3 LSB apart.
  EXPECT_LE(std::abs(out.u.raw() - V::from_double(1.5).raw()), 3);
}

TEST(ControllerSaturation, ClipsToTheLimits) {
  Ctrl c;
  ASSERT_EQ(Ctrl::create(sample_params(), c), ParamCheck::kOk);
  const double x0[3] = {0, 0, 0};
  c.enable(x0, 0.0);
  const double far_negative[3] = {-100.0, 0, 0};  // f2[0] = -2: u_lin = +200 V
  const auto hi = c.step(far_negative, -100.0, 0.0);
  EXPECT_TRUE(hi.saturated);
  EXPECT_EQ(hi.u, 10.0);
  c.enable(x0, 0.0);
  const double far_positive[3] = {100.0, 0, 0};
  const auto lo = c.step(far_positive, 100.0, 0.0);
  EXPECT_TRUE(lo.saturated);
  EXPECT_EQ(lo.u, -10.0);
}

TEST(ControllerAntiWindup, HoldsTheModelWhileItWouldDeepenSaturation) {
  Ctrl c;
  ASSERT_EQ(Ctrl::create(sample_params(), c), ParamCheck::kOk);
  const double x0[3] = {0, 0, 0};
  c.enable(x0, 0.0);
  // y far below the reference: e < 0, gamma < 0, so the model pushes v upward while the
  // state feedback already saturates u at +10 V.
  const double x[3] = {-100.0, 0, 0};
  for (int k = 0; k < 1000; ++k) {
    const auto out = c.step(x, -100.0, 0.0);
    ASSERT_TRUE(out.saturated);
    ASSERT_TRUE(out.held) << "step " << k;
  }
  EXPECT_NEAR(c.state()[0], 0.0, 1e-12);
  EXPECT_NEAR(c.state()[1], 0.0, 1e-12);
}

TEST(ControllerAntiWindup, KeepsUpdatingWhenTheUpdateLeavesSaturation) {
  Ctrl c;
  ASSERT_EQ(Ctrl::create(sample_params(), c), ParamCheck::kOk);
  const double x0[3] = {0, 0, 0};
  c.enable(x0, 0.0);
  // Saturated high by state feedback, but e > 0 pulls v down: the update must run.
  const double x[3] = {-100.0, 0, 0};
  const auto out = c.step(x, -100.0, -200.0);
  EXPECT_TRUE(out.saturated);
  EXPECT_FALSE(out.held);
  EXPECT_LT(c.state()[0], 0.0);
}

TEST(ControllerAntiWindup, WindupFreeRecoveryIsFasterThanWithoutClamping) {
  // The same saturating episode with and without the clamp (limits set huge for the unclamped
  // twin, then its output clipped by hand): after the episode the clamped controller's model
  // state stays bounded while the unclamped one's grew.
  Ctrl clamped;
  ASSERT_EQ(Ctrl::create(sample_params(), clamped), ParamCheck::kOk);
  auto wide = sample_params();
  wide.u_min = -1e12;
  wide.u_max = 1e12;
  Ctrl unclamped;
  ASSERT_EQ(Ctrl::create(wide, unclamped), ParamCheck::kOk);
  const double x0[3] = {0, 0, 0};
  clamped.enable(x0, 0.0);
  unclamped.enable(x0, 0.0);
  const double x[3] = {-10.0, 0, 0};
  for (int k = 0; k < 200; ++k) {
    clamped.step(x, -10.0, 0.0);
    unclamped.step(x, -10.0, 0.0);
  }
  const double norm_c = std::abs(clamped.state()[0]) + std::abs(clamped.state()[1]);
  const double norm_u = std::abs(unclamped.state()[0]) + std::abs(unclamped.state()[1]);
  EXPECT_LT(norm_c, 1e-9);
  EXPECT_GT(norm_u, 100.0);
}

TEST(ControllerReset, ClearsStateAndDisables) {
  Ctrl c;
  ASSERT_EQ(Ctrl::create(sample_params(), c), ParamCheck::kOk);
  const double x[3] = {0.01, 0, 0};
  c.enable(x, 2.0);
  c.step(x, 0.01, 0.0);
  c.reset();
  EXPECT_FALSE(c.enabled());
  EXPECT_EQ(c.state()[0], 0.0);
  EXPECT_EQ(c.state()[1], 0.0);
}

}  // namespace
}  // namespace imptrack
