// The paper's claim, asymptotic tracking, in process (no bus): the hydraulic plant at the
// nominal q discretised exactly, the paper's gains at 10 kHz without delay (a rate at which that
// loop is stable: spectral radius 0.99991), y_r = 0.02 sin(0.2 t), F_L = 1000 sin(0.2 t) N.
#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "imptrack/controller.hpp"
#include "imptrack/fixed.hpp"
#include "imptrack/model/closed_loop.hpp"
#include "imptrack/model/controller_design.hpp"
#include "imptrack/scaling.hpp"

namespace imptrack {
namespace {

constexpr double kRateHz = 10000.0;

ControllerParams<double, double, 3, 2> paper_params_10khz() {
  Eigen::VectorXd d(2), f1(2), f2(3);
  d << 0.0, 0.04;
  f1 << -1428.57, -714.286;
  f2 << -357.143, -17.1429, -8.57143e-6;
  return model::discrete_params<3, 2>(d, f1, f2, 1.0 / kRateHz, 10.0);
}

model::LoopSpec paper_spec() {
  model::LoopSpec spec;
  spec.q = model::kQNominal;
  spec.rate_hz = kRateHz;
  spec.delay_samples = 0;
  spec.duration_s = 60.0;
  return spec;
}

TEST(ClosedLoop, DoubleTracksAsymptoticallyToOneNanometre) {
  Controller<double, double, 3, 2> c;
  ASSERT_EQ((Controller<double, double, 3, 2>::create(paper_params_10khz(), c)), ParamCheck::kOk);
  const auto r = model::run_closed_loop(c, paper_spec());
  RecordProperty("max_abs_error_last_10s_m", std::to_string(r.max_abs_error_window));
  std::printf("double: max |e| over the last 10 s = %.3e m, peak |u| = %.3f V\n",
              r.max_abs_error_window, r.peak_abs_u);
  EXPECT_LE(r.max_abs_error_window, 1e-9);
  EXPECT_LE(r.peak_abs_u, 10.0);
}

TEST(ClosedLoop, FloatTracksWithinTheFloatBound) {
  // float has a 24-bit mantissa (ulp 6e-8 relative). At 10 kHz each step adds to the model state
  // an increment of ~1e-4 of its size, so the increment keeps only ~11 significant bits and the
  // internal model integrates with ~5e-4 relative error per step; cos(wT) = 1 - 2e-10 rounds to
  // exactly 1. Measured here 4.8e-6 m; bound 1e-5 m (half the SIL's 20 um). At 1 kHz the
  // increment is 10 times larger relative to the state and the error correspondingly smaller.
  // This is why the MCU build without double-precision FPU uses fixed point with a 64-bit
  // accumulator rather than float at high rates.
  const auto pd = paper_params_10khz();
  const auto pf = convert_params<float, float>(pd, Scaling<3, 2>::identity());
  Controller<float, float, 3, 2> c;
  ASSERT_EQ((Controller<float, float, 3, 2>::create(pf, c)), ParamCheck::kOk);
  const auto r = model::run_closed_loop(c, paper_spec());
  RecordProperty("max_abs_error_last_10s_m", std::to_string(r.max_abs_error_window));
  std::printf("float: max |e| over the last 10 s = %.3e m\n", r.max_abs_error_window);
  EXPECT_LE(r.max_abs_error_window, 1e-5);
}

// Fixed point: signals Q24 (range +-128), coefficients Q29 (range +-4). Power-of-two scales put
// each signal's expected range well inside +-128 (position +-0.125 m, velocity +-2 m/s, pressure
// +-8.4 MPa, command and v +-32 V, the model's second state +-8) so that every scaled
// coefficient fits (f_2 scaled: -1.39, -1.07, -2.25) and the LSBs are fine (position 5.8e-11 m,
// command 1.5e-8 V).
using FixedValue = Fixed<24>;
using FixedCoef = Fixed<29>;

Scaling<3, 2> fixed_scaling() {
  Scaling<3, 2> s{};
  s.x[0] = 1.0 / 1024.0;  // m
  s.x[1] = 1.0 / 64.0;    // m/s
  s.x[2] = 65536.0;       // Pa
  s.y = 1.0 / 1024.0;
  s.u = 0.25;  // V
  s.c[0] = 0.25;
  s.c[1] = 1.0 / 16.0;
  return s;
}

TEST(ClosedLoop, FixedPointTracksWithinTheStatedBound) {
  // Bound: 50 nm. Error sources: signal LSBs (position 5.8e-11 m, command 1.5e-8 V), one
  // rounding per dot product into the model state (state LSBs 1.5e-8 V and 3.7e-9), and the
  // quantised coefficients, which move the internal model's eigenvalues off exp(+-j 0.2 T) by up
  // to about 2^-30 / 1.6e-5 = 6e-5 relative in frequency (Phi's off-diagonal entries are 2.5e-5
  // and 1.6e-5, i.e. ~13000 and ~8600 LSB), so the internal model no longer cancels the
  // reference exactly. Their shares were not separated; the total was measured at 1.9e-8 m. The
  // bound is 2.7 times that and 400 times below the SIL's 20 um requirement.
  const auto pd = paper_params_10khz();
  const auto s = fixed_scaling();
  const auto pq = convert_params<FixedValue, FixedCoef>(pd, s);
  Controller<FixedValue, FixedCoef, 3, 2> c;
  ASSERT_EQ((Controller<FixedValue, FixedCoef, 3, 2>::create(pq, c)), ParamCheck::kOk);
  const auto r = model::run_closed_loop(c, paper_spec(), s);
  RecordProperty("max_abs_error_last_10s_m", std::to_string(r.max_abs_error_window));
  std::printf("fixed Q24/Q29: max |e| over the last 10 s = %.3e m, peak |u| = %.3f V\n",
              r.max_abs_error_window, r.peak_abs_u);
  EXPECT_LE(r.max_abs_error_window, 50e-9);
  EXPECT_LE(r.peak_abs_u, 10.0);
}

}  // namespace
}  // namespace imptrack
