// Output feedback in the firmware's SIL path, in process (the same Node and Axis as the firmware,
// sil/inprocess): the shipped gains with position and load pressure only, the velocity from the
// generated observer (parameter set hydraulic_observer_1khz), beside full-state feedback
// (hydraulic_1khz), 60 s lockstep at the nominal q and the 8 vertices of Q, delay 1.
//   - linear plant: max |e| over the last 10 s <= 20 um and |u| <= 10 V with the observer, in
//     double and in fixed point; the table also has the filtered difference (100 Hz), run in the
//     model loop below with the bus's quantisation (it has no firmware parameter set; the
//     observer in the same model loop shows what that loop gives against the SIL's figures);
//   - the SENSOR velocity field is not read: with noise on it the observer run is the same to
//     the byte (CSV), while the full-state run changes;
//   - nonlinear plant (docs/nonlinear-plant.md): full state does not meet 20 um there (a known
//     finding); the observer's figures beside it, asserted stable (no safe state, |u| within
//     the valve's range), no worse than full state by the factor stated below, and meeting the
//     20 um requirement at every point (it does with the default friction, 16.6 um at v5).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "imptrack/controller.hpp"
#include "imptrack/estimator.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/linear.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"
#include "imptrack/params/hydraulic_observer_1khz_estimator.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/sil/inprocess.hpp"

namespace {

namespace ip = imptrack::sil::inprocess;
namespace model = imptrack::model;
namespace hp = imptrack::params::hydraulic_1khz;
namespace he = imptrack::params::hydraulic_observer_1khz_estimator;

constexpr double kTailLimit = 20e-6;  // m: max |e| over the last 10 s (the synthesis requirement)
constexpr double kULimit = 10.0;      // V: the valve's range

std::vector<model::Scenario> box_points() {
  std::vector<model::Scenario> pts{{"nominal", model::kQNominal}};
  for (const auto& v : model::box_vertices()) pts.push_back(v);
  return pts;
}

ip::Result run(const model::Scenario& p, const std::string& params, const std::string& arith,
               ip::Settings set = {}, std::FILE* csv = nullptr) {
  set.params = params;
  set.arith = arith;
  EXPECT_EQ(ip::check(set), "");
  ip::Scenario sc;
  sc.name = p.name;
  sc.q = p.q;
  ip::Outputs o;
  o.csv = csv;
  return ip::run(sc, set, o);
}

// The model loop for the estimator the firmware has no parameter set for: the linear plant at q
// (exact ZOH with the load force), the double controller on the estimate, delay 1, the paper's
// reference and the SIL's default load 1000 sin(0.2 t) N, with the bus's quantisation (SENSOR
// position and pressure, COMMAND voltage in their DBC units). Max |e| over the last 10 s and
// peak |u| (NaN error if the loop diverges). Run with the observer header too, to show that it
// reproduces the SIL's figures.
struct ModelRun {
  double max_e = 0, peak_u = 0;
};
template <std::size_t M>
ModelRun model_loop(const model::Q& q, const imptrack::EstimatorParams<double, 3, 2, M>& ep) {
  using imptrack::protocol::CommandMsg;
  using imptrack::protocol::SensorMsg;
  const double ts = 1e-3;
  imptrack::StateEstimator<double, double, 3, 2, M> est;
  EXPECT_EQ((decltype(est)::create(ep, est)), imptrack::ParamCheck::kOk);
  imptrack::Controller<double, double, 3, 2> ctrl;
  EXPECT_EQ((decltype(ctrl)::create(hp::kDouble, ctrl)), imptrack::ParamCheck::kOk);
  const model::StateSpace ss = model::hydraulic_model(q);
  Eigen::Matrix<double, 3, 2> bw;
  bw << ss.b, ss.d;
  const model::Discrete d = model::zoh(ss.a, bw, ts);
  const double x0[3] = {0, 0, 0};
  ctrl.enable(x0, 0.0);
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  double held = 0.0;
  ModelRun r;
  for (long k = 0; k < 60000; ++k) {
    const double t = static_cast<double>(k) * ts;
    const double yr = 0.02 * std::sin(0.2 * t);
    const double y[2] = {SensorMsg::kPosition.to_physical(SensorMsg::kPosition.to_raw(x(0))),
                         SensorMsg::kPressure.to_physical(SensorMsg::kPressure.to_raw(x(2)))};
    double xh[3];
    est.estimate(y, xh);
    const auto out = ctrl.step(xh, y[0], yr);
    est.advance(y, held);
    if (k >= 50000) r.max_e = std::max(r.max_e, std::abs(x(0) - yr));
    const double u = CommandMsg::kValveVoltage.to_physical(CommandMsg::kValveVoltage.to_raw(out.u));
    r.peak_u = std::max(r.peak_u, std::abs(u));
    const Eigen::Vector2d in(held, 1000.0 * std::sin(0.2 * t));
    x = d.ad * x + d.bd * in;
    held = u;
    if (!x.allFinite()) return {NAN, r.peak_u};
  }
  return r;
}
// The filtered difference v^[k] = a v^[k-1] + (1 - a) (x_p[k] - x_p[k-1]) / T with the design
// tool's default cutoff (rate / 10 = 100 Hz), in its form (design_filtered_difference): w =
// [v^[k-1], x_p[k-1]].
imptrack::EstimatorParams<double, 3, 2, 2> filtered_difference() {
  const double ts = 1e-3, a = std::exp(-2.0 * M_PI * 100.0 * ts), beta = (1.0 - a) / ts;
  imptrack::EstimatorParams<double, 3, 2, 2> ep{};
  ep.fe[0][0] = a;
  ep.fe[0][1] = -beta;
  ep.ge[0][0] = beta;
  ep.ge[1][0] = 1.0;
  ep.ce[1][0] = a;
  ep.ce[1][1] = -beta;
  ep.de[0][0] = 1.0;
  ep.de[1][0] = beta;
  ep.de[2][1] = 1.0;
  return ep;
}

TEST(SilObserver, LinearPlantTracksAtEveryVertexWithPositionAndPressureOnly) {
  std::printf("linear plant, 60 s lockstep, delay 1; max |e| last 10 s (m) / peak |u| (V)\n");
  std::printf("%-8s %-22s %-22s %-22s %-22s %-22s\n", "q", "SIL full state (double)",
              "SIL observer (double)", "SIL observer (fixed)", "model observer",
              "model filt. diff.");
  int fd_failed = 0;
  for (const auto& p : box_points()) {
    const ip::Result fs = run(p, "hydraulic_1khz", "double");
    const ip::Result od = run(p, "hydraulic_observer_1khz", "double");
    const ip::Result ox = run(p, "hydraulic_observer_1khz", "fixed");
    const ModelRun mo = model_loop(p.q, he::kDouble);
    const ModelRun fd = model_loop(p.q, filtered_difference());
    std::printf(
        "%-8s %10.3e / %-9.3f  %10.3e / %-9.3f  %10.3e / %-9.3f  %10.3e / %-9.3f  %10.3e / "
        "%-9.3f\n",
        p.name.c_str(), fs.plant.stats.max_abs_error_window, fs.plant.stats.peak_abs_u,
        od.plant.stats.max_abs_error_window, od.plant.stats.peak_abs_u,
        ox.plant.stats.max_abs_error_window, ox.plant.stats.peak_abs_u, mo.max_e, mo.peak_u,
        fd.max_e, fd.peak_u);
    EXPECT_LE(mo.max_e, kTailLimit) << p.name;
    for (const ip::Result* r : {&fs, &od, &ox}) {
      ASSERT_TRUE(r->ok()) << p.name << ": " << r->failure;
      EXPECT_EQ(r->plant.stats.steps, 60000) << p.name;
      EXPECT_EQ(r->firmware.axis.safe_state_entries, 0u) << p.name;
      EXPECT_LE(r->plant.stats.max_abs_error_window, kTailLimit) << p.name;
      EXPECT_LE(r->plant.stats.peak_abs_u, kULimit) << p.name;
    }
    if (!(fd.max_e <= kTailLimit && fd.peak_u <= kULimit)) ++fd_failed;
  }
  // reported, not required: the task compares it, the firmware ships the observer
  std::printf("filtered difference: requirement missed at %d of 9 points\n", fd_failed);
}

// The SENSOR frame's velocity field carries noise (0.1 m/s rms, inside the plausibility range):
// the observer set's run is the same to the byte, the full-state set's is not.
TEST(SilObserver, TheSensorVelocityFieldIsNotRead) {
  auto csv_of = [](const std::string& params, double noise) {
    std::FILE* f = std::tmpfile();
    EXPECT_NE(f, nullptr);
    ip::Settings set;
    set.duration_s = 20.0;
    set.noise_seed = 7;
    set.noise_velocity = noise;
    const ip::Result r = run({"nominal", model::kQNominal}, params, "fixed", set, f);
    EXPECT_TRUE(r.ok()) << r.failure;
    EXPECT_EQ(r.firmware.axis.safe_state_entries, 0u);
    std::string text;
    std::rewind(f);
    char buf[4096];
    for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) text.append(buf, n);
    std::fclose(f);
    return text;
  };
  const std::string quiet = csv_of("hydraulic_observer_1khz", 0.0);
  const std::string noisy = csv_of("hydraulic_observer_1khz", 0.1);
  EXPECT_GT(quiet.size(), 20000u * 20u);
  EXPECT_TRUE(quiet == noisy) << "the observer set's run changed with the velocity field";
  EXPECT_FALSE(csv_of("hydraulic_1khz", 0.0) == csv_of("hydraulic_1khz", 0.1))
      << "the noise did not reach a full-state firmware";
}

// The estimator feeds the command of the delay it was designed for: another delay is refused.
TEST(SilObserver, ADelayOtherThanTheEstimatorsIsRefused) {
  ip::Settings set;
  set.params = "hydraulic_observer_1khz";
  set.delay = 0;
  EXPECT_EQ(ip::check(set),
            "delay: must be 1 with parameter set 'hydraulic_observer_1khz' (its estimator is "
            "designed for that command delay)");
  set.params = "hydraulic_1khz";
  EXPECT_EQ(ip::check(set), "");  // full state: the delay is the run's choice
}

// The nonlinear plant (every effect on, defaults): figures side by side. Asserted: every run
// completes, never enters the safe state, |u| within the valve's range, the observer's worst
// tail error over the box at most kNonlinearFactor x full state's worst (the hunting limit cycle
// of docs/nonlinear-plant.md is the friction's and the valve's; the observer must not make it
// materially worse), and the observer loop within the 20 um requirement at every point.
constexpr double kNonlinearFactor = 2.0;
TEST(SilObserver, NonlinearPlantObserverBesideFullState) {
  ip::Settings set;
  set.plant_model = imptrack::plant::PlantModel::kNonlinear;
  std::printf("nonlinear plant, 60 s lockstep, delay 1; max |e| last 10 s (m) / peak |u| (V)\n");
  std::printf("%-8s %-22s %-22s %-22s\n", "q", "full state (double)", "observer (double)",
              "observer (fixed)");
  double worst_fs = 0, worst_od = 0, worst_ox = 0;
  int met_fs = 0, met_od = 0;
  for (const auto& p : box_points()) {
    const ip::Result fs = run(p, "hydraulic_1khz", "double", set);
    const ip::Result od = run(p, "hydraulic_observer_1khz", "double", set);
    const ip::Result ox = run(p, "hydraulic_observer_1khz", "fixed", set);
    std::printf("%-8s %10.3e / %-9.3f %10.3e / %-9.3f %10.3e / %-9.3f\n", p.name.c_str(),
                fs.plant.stats.max_abs_error_window, fs.plant.stats.peak_abs_u,
                od.plant.stats.max_abs_error_window, od.plant.stats.peak_abs_u,
                ox.plant.stats.max_abs_error_window, ox.plant.stats.peak_abs_u);
    for (const ip::Result* r : {&fs, &od, &ox}) {
      ASSERT_TRUE(r->ok()) << p.name << ": " << r->failure;
      EXPECT_EQ(r->firmware.axis.safe_state_entries, 0u) << p.name;
      EXPECT_LE(r->plant.stats.peak_abs_u, kULimit) << p.name;
    }
    worst_fs = std::max(worst_fs, fs.plant.stats.max_abs_error_window);
    worst_od = std::max(worst_od, od.plant.stats.max_abs_error_window);
    worst_ox = std::max(worst_ox, ox.plant.stats.max_abs_error_window);
    met_fs += fs.plant.stats.max_abs_error_window <= kTailLimit;
    met_od += od.plant.stats.max_abs_error_window <= kTailLimit;
  }
  std::printf(
      "worst over the box: full state %.3e m, observer %.3e m (fixed %.3e m); 20 um met "
      "at %d of 9 points with full state, %d of 9 with the observer (double)\n",
      worst_fs, worst_od, worst_ox, met_fs, met_od);
  EXPECT_LE(worst_od, kNonlinearFactor * worst_fs);
  EXPECT_LE(worst_ox, kNonlinearFactor * worst_fs);
  // The tracking requirement on the nonlinear plant with the default friction and servo valve:
  // held with position and load pressure measured (double and fixed point), at every point.
  // Not a margin: with 1.5 times the seal friction v5 misses it (docs/nonlinear-plant.md).
  EXPECT_EQ(met_od, 9);
  EXPECT_LE(worst_od, kTailLimit);
  EXPECT_LE(worst_ox, kTailLimit);
}

}  // namespace
