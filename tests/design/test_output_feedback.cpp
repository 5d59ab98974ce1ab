// Output feedback in the design tool: the [sensors] table, the estimators and the sampled-data
// loop with them (label: design).
#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "design.hpp"
#include "estimator.hpp"
#include "imptrack/controller.hpp"
#include "imptrack/estimator.hpp"
#include "imptrack/model/linear.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"
#include "output_feedback.hpp"
#include "spec.hpp"

using namespace imptrack;
using namespace imptrack::design;

namespace {

std::string spec_text() {
  std::ifstream in(IMPTRACK_SPEC);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Spec with_sensors(const std::string& table) {
  return parse_spec_toml(spec_text() + "\n[sensors]\n" + table + "\n", "inline");
}

std::vector<double> shipped_gains() {
  namespace p = imptrack::params::hydraulic_1khz;
  return std::vector<double>(std::begin(p::kGains), std::end(p::kGains));
}

// The spec without the spool, for the checks of the loop algebra (no unmodelled dynamics).
Spec pure_gain(Spec s) {
  s.actuator = Actuator{};
  return s;
}

std::vector<std::complex<double>> sorted_eigs(const Eigen::MatrixXd& m) {
  const Eigen::VectorXd d = model::balance(m);
  const Eigen::MatrixXd bal = d.cwiseInverse().asDiagonal() * m * d.asDiagonal();
  const Eigen::VectorXcd ev = Eigen::EigenSolver<Eigen::MatrixXd>(bal, false).eigenvalues();
  std::vector<std::complex<double>> v(ev.data(), ev.data() + ev.size());
  std::sort(v.begin(), v.end(), [](auto a, auto b) {
    return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
  });
  return v;
}

constexpr double kTs = 1e-3;

}  // namespace

TEST(Sensors, DefaultIsEveryStateMeasured) {
  const Spec s = load_spec(IMPTRACK_SPEC);
  EXPECT_FALSE(s.sensors.present);
  EXPECT_EQ(s.measured(), (std::vector<std::size_t>{0, 1, 2}));
  const Spec o = with_sensors("measured = [\"P_L\", \"x_p\"]");
  EXPECT_TRUE(o.sensors.present);
  EXPECT_EQ(o.measured(), (std::vector<std::size_t>{0, 2}));  // in state order
}

TEST(Sensors, ObservabilityOverTheBox) {
  EXPECT_TRUE(check_observability(with_sensors("measured = [\"x_p\"]")).ok);
  EXPECT_TRUE(check_observability(with_sensors("measured = [\"x_p\", \"P_L\"]")).ok);
  const Solvability bad = check_observability(with_sensors("measured = [\"v_p\", \"P_L\"]"));
  EXPECT_FALSE(bad.ok);  // x_p enters nothing: never observable
  EXPECT_EQ(bad.field, "sensors.measured");
  EXPECT_NE(bad.message.find("beta="), std::string::npos) << bad.message;
}

// With every state measured the estimator loop is the full-state loop of sd_closed_loop, with
// and without the spool.
TEST(EstimatorLoop, FullStateIsTheExistingLoop) {
  const Spec s = load_spec(IMPTRACK_SPEC);
  const std::vector<double> f = shipped_gains();
  const Estimator e = full_state_estimator(s);
  ASSERT_TRUE(s.actuator.present);
  const std::vector<std::pair<Spec, std::vector<double>>> loops{{pure_gain(s), f},
                                                                {loop_spec(s), loop_gains(s, f)}};
  for (const auto& [ls, g] : loops) {
    for (const auto& t : vertices_t(ls)) {
      for (int delay : {0, 1}) {
        const Eigen::MatrixXd a = estimator_loop(ls, f, e, t, kTs, delay);
        const Eigen::MatrixXd b = sd_closed_loop(ls, g, t, kTs, delay);
        ASSERT_EQ(a.rows(), b.rows());
        EXPECT_LE((a - b).cwiseAbs().maxCoeff(), 1e-12 * b.cwiseAbs().maxCoeff());
      }
    }
  }
}

// Separation at the nominal plant (the observer's own model): the loop's eigenvalues are those
// of the full-state loop and the observer's poles exp(-2 pi f_o T), for either channel and delay.
TEST(EstimatorLoop, ObserverSeparatesAtTheNominalPlant) {
  const Spec s = pure_gain(with_sensors("measured = [\"x_p\", \"P_L\"]"));
  const std::vector<double> f = shipped_gains();
  const double bw = 40.0, pole = std::exp(-2 * M_PI * bw * kTs);
  ASSERT_EQ(observer_channels(s, kTs), (std::vector<std::size_t>{0, 2}));
  for (std::size_t ch : {std::size_t{0}, std::size_t{2}}) {
    const Estimator e = design_observer(s, kTs, bw, ch);
    ASSERT_EQ(e.order(), 1);
    EXPECT_NEAR(e.fe(0, 0), pole, 1e-12);
    for (int delay : {0, 1}) {
      auto got = sorted_eigs(estimator_loop(s, f, e, s.nominal_t(), kTs, delay));
      auto want = sorted_eigs(sd_closed_loop(s, f, s.nominal_t(), kTs, delay));
      want.push_back(pole);
      std::sort(want.begin(), want.end(), [](auto a, auto b) {
        return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
      });
      ASSERT_EQ(got.size(), want.size());
      for (std::size_t i = 0; i < got.size(); ++i)
        EXPECT_LT(std::abs(got[i] - want[i]), 1e-6) << "channel " << ch << " delay " << delay;
    }
  }
}

// The observer on its own model: the velocity error decays exactly as pole^k from any start.
TEST(EstimatorLoop, ObserverErrorDecaysAtItsPole) {
  const Spec s = with_sensors("measured = [\"x_p\", \"P_L\"]");
  const Estimator e = design_observer(s, kTs, 50.0, 0);
  const PlantAt p = plant_at(s, s.nominal_t());
  const model::Discrete d = model::zoh(p.a, p.b, kTs);
  Eigen::Vector3d x(0.01, 0.2, 1e6);
  Eigen::VectorXd w = Eigen::VectorXd::Zero(1);  // the estimate starts at v = 0 - ...
  auto y_of = [](const Eigen::Vector3d& xx) { return Eigen::Vector2d(xx(0), xx(2)); };
  w(0) = -(e.de.row(1) * y_of(x))(0);  // ... i.e. v^ = 0 at k = 0
  double err0 = 0;
  for (int k = 0; k < 40; ++k) {
    const double u = 2.0 * std::sin(0.05 * k);
    const Eigen::Vector2d y = y_of(x);
    const Eigen::VectorXd xh = e.ce * w + e.de * y;
    const double err = xh(1) - x(1);
    if (k == 0) err0 = err;
    EXPECT_NEAR(xh(0), x(0), 1e-15);
    EXPECT_NEAR(err, err0 * std::pow(e.fe(0, 0), k), 1e-9 * std::abs(err0)) << k;
    w = e.fe * w + e.ge * y + e.he * u;
    x = d.ad * x + d.bd * u;
  }
}

// The filtered difference of a ramp converges to its slope; its filter pole is exp(-2 pi f_c T).
TEST(EstimatorLoop, FilteredDifferenceOfARamp) {
  const Spec s = with_sensors("measured = [\"x_p\", \"P_L\"]");
  ASSERT_EQ(difference_sources(s), (std::vector<std::size_t>{0}));
  const Estimator e = design_filtered_difference(s, kTs, 100.0);
  const double a = std::exp(-2 * M_PI * 100.0 * kTs);
  Eigen::VectorXd w = Eigen::VectorXd::Zero(2);
  double vh = 0, prev = 0;
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector2d y(0.3 * k * kTs, 5e5);
    const Eigen::VectorXd xh = e.ce * w + e.de * y;
    const double want = a * vh + (1 - a) * (y(0) - prev) / kTs;  // the hand-written form
    EXPECT_NEAR(xh(1), want, 1e-12);
    vh = xh(1);
    prev = y(0);
    w = e.fe * w + e.ge * y;
  }
  EXPECT_NEAR(vh, 0.3, 1e-9);
  // not applicable when the unmeasured state is not a measured one's derivative
  EXPECT_TRUE(difference_sources(with_sensors("measured = [\"x_p\", \"v_p\"]")).empty());
}

// The report's full-state row is the existing analysis of the loop as built (with the spool).
TEST(OutputFeedback, FullStateRowIsTheExistingAnalysis) {
  const Spec s = with_sensors("measured = [\"x_p\", \"P_L\"]\nobserver_bandwidth_hz = 20");
  const std::vector<double> f = shipped_gains();
  const OutputFeedbackReport r = output_feedback_analysis(s, f, 1000.0, 1, false);
  ASSERT_EQ(r.loops.size(), 3U);
  const Spec ls = loop_spec(s);
  const SdResult sd = analyze_sampled(ls, loop_gains(s, f), kTs, 1, 9, true);
  const RobustMargin rm = robustness_margin(ls, loop_gains(s, f), kTs, 1);
  EXPECT_DOUBLE_EQ(r.loops[0].sd.rho, sd.rho);
  EXPECT_DOUBLE_EQ(r.loops[0].margin.margin, rm.margin);
  // the observer row: the given bandwidth, a channel chosen, a radius over the box
  ASSERT_TRUE(r.loops[1].applicable);
  EXPECT_DOUBLE_EQ(r.loops[1].est.bandwidth_hz, 20.0);
  EXPECT_TRUE(std::isfinite(r.loops[1].sd.rho));
  EXPECT_EQ(r.observer_certified, r.loops[1].decay_ok);
  ASSERT_TRUE(r.loops[2].applicable);
  EXPECT_DOUBLE_EQ(r.loops[2].est.bandwidth_hz, 100.0);  // rate / 10
}

// The estimator header: generated for a certified observer loop with the designed
// coefficients; refused (never written) for one that is not certified.
TEST(EstimatorHeader, OnlyForACertifiedObserverLoop) {
  const Spec s = with_sensors("measured = [\"x_p\", \"P_L\"]\nobserver_bandwidth_hz = 20");
  const std::vector<double> f = shipped_gains();
  const OutputFeedbackReport ok = output_feedback_analysis(s, f, 1000.0, 1, false);
  ASSERT_TRUE(ok.observer_certified);
  const std::string h = make_estimator_header(s, ok, f, 1000.0, 1, "test");
  char fe[64];
  std::snprintf(fe, sizeof fe, "{{%.17g}}", ok.loops[1].est.fe(0, 0));
  EXPECT_NE(h.find(fe), std::string::npos) << h;
  EXPECT_NE(h.find("kMeasured[kP] = {0, 2}"), std::string::npos);
  EXPECT_NE(h.find("EstimatorParams<float, 3, 2, 1> kFloat"), std::string::npos);
  // 400 Hz with a one-sample delay: below the loop's minimum stable rate (about 450 Hz)
  const OutputFeedbackReport bad = output_feedback_analysis(s, f, 400.0, 1, false);
  ASSERT_FALSE(bad.observer_certified);
  EXPECT_GE(bad.loops[1].sd.rho, 1.0);
  EXPECT_THROW(make_estimator_header(s, bad, f, 400.0, 1, "test"), std::logic_error);
}

// The firmware stages as the firmware runs them (estimate, controller step, advance with the
// command the valve holds) reproduce the analysed loop: the same trajectory as iterating
// estimator_loop's matrix, on the nominal plant without the spool, one-sample delay.
TEST(EstimatorLoop, FirmwareStagesReproduceTheAnalysedLoop) {
  namespace hp = imptrack::params::hydraulic_1khz;
  const Spec s = pure_gain(with_sensors("measured = [\"x_p\", \"P_L\"]"));
  const std::vector<double> f = shipped_gains();
  const Estimator e = design_observer(s, kTs, 20.0, 0);
  EstimatorParams<double, 3, 2, 1> ep{};
  ep.fe[0][0] = e.fe(0, 0);
  for (int j = 0; j < 2; ++j) ep.ge[0][j] = e.ge(0, j);
  ep.he[0] = e.he(0, 0);
  for (int i = 0; i < 3; ++i) {
    ep.ce[i][0] = e.ce(i, 0);
    for (int j = 0; j < 2; ++j) ep.de[i][j] = e.de(i, j);
  }
  StateEstimator<double, double, 3, 2, 1> est;
  ASSERT_EQ((StateEstimator<double, double, 3, 2, 1>::create(ep, est)), ParamCheck::kOk);
  Controller<double, double, 3, 2> ctrl;
  ASSERT_EQ((Controller<double, double, 3, 2>::create(hp::kDouble, ctrl)), ParamCheck::kOk);

  const std::vector<double> t = s.nominal_t();
  const PlantAt p = plant_at(s, t);
  const model::Discrete d = model::zoh(p.a, p.b, kTs);
  Eigen::Vector3d x(2e-4, 0.0, 0.0);  // a small offset: no saturation
  double ud = 0.0;
  const double x0[3] = {x(0), x(1), x(2)};
  ctrl.enable(x0, ud);  // bumpless: x_c so that the first command is ud (with the true state)
  const Eigen::MatrixXd m = estimator_loop(s, f, e, t, kTs, 1);
  ASSERT_EQ(m.rows(), 3 + 2 + 1 + 1);
  Eigen::VectorXd z(7);
  z << x, ctrl.state()[0], ctrl.state()[1], ud, est.state()[0];
  double worst = 0;
  for (int k = 0; k < 400; ++k) {
    const double y[2] = {x(0), x(2)};
    double xh[3];
    est.estimate(y, xh);
    const auto out = ctrl.step(xh, x(0), 0.0);
    ASSERT_FALSE(out.saturated);
    est.advance(y, ud);  // the valve holds the previous command over this sample
    x = d.ad * x + d.bd * ud;
    ud = out.u;
    z = m * z;
    worst = std::max(
        worst, (z.head(3) - x).cwiseQuotient(Eigen::Vector3d(0.2, 1.0, 3e7)).cwiseAbs().maxCoeff());
    EXPECT_NEAR(z(5), ud, 1e-9 * (1 + std::abs(ud)));
  }
  EXPECT_LT(std::abs(x(0)), 0.05 * x0[0]);  // the loop regulated the offset (measured: 1.8e-6 m)
  EXPECT_LT(worst, 1e-10);  // relative to the state ranges (measured: 7e-18; feeding the new
                            // command instead of the held one gives 5.6e-5)
}
