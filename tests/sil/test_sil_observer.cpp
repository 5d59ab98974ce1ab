// Output feedback in the firmware's SIL path, in process (the same Node and Axis as the firmware,
// sil/inprocess): the shipped gains with position and load pressure only, the velocity from the
// generated observer (parameter set hydraulic_observer_1khz) or from the generated filtered
// difference of the position (hydraulic_difference_1khz, 100 Hz), beside full-state feedback
// (hydraulic_1khz), 60 s lockstep at the nominal q and the 8 vertices of Q, delay 1.
//   - linear plant: max |e| over the last 10 s <= 20 um and |u| <= 10 V with either estimator,
//     in double and in fixed point;
//   - the SENSOR velocity field is not read: with noise on it the observer and difference runs
//     are the same to the byte (CSV), while the full-state run changes;
//   - nonlinear plant (docs/nonlinear-plant.md): full state does not meet 20 um there (a known
//     finding); the estimators' figures beside it, asserted stable (no safe state, |u| within
//     the valve's range); the observer also no worse than full state by the factor stated
//     below, and meeting the 20 um requirement at every point (it does with the default
//     friction, 16.6 um at v5). The difference's figures are printed, not held to a bound.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "imptrack/model/hydraulic.hpp"
#include "imptrack/sil/inprocess.hpp"

namespace {

namespace ip = imptrack::sil::inprocess;
namespace model = imptrack::model;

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

TEST(SilObserver, LinearPlantTracksAtEveryVertexWithPositionAndPressureOnly) {
  std::printf("linear plant, 60 s lockstep, delay 1; max |e| last 10 s (m) / peak |u| (V)\n");
  std::printf("%-8s %-20s %-20s %-20s %-20s %-20s\n", "q", "full state (double)",
              "observer (double)", "observer (fixed)", "difference (double)", "difference (fixed)");
  double worst_dd = 0, worst_dx = 0;
  for (const auto& p : box_points()) {
    const ip::Result fs = run(p, "hydraulic_1khz", "double");
    const ip::Result od = run(p, "hydraulic_observer_1khz", "double");
    const ip::Result ox = run(p, "hydraulic_observer_1khz", "fixed");
    const ip::Result dd = run(p, "hydraulic_difference_1khz", "double");
    const ip::Result dx = run(p, "hydraulic_difference_1khz", "fixed");
    std::printf("%-8s", p.name.c_str());
    for (const ip::Result* r : {&fs, &od, &ox, &dd, &dx})
      std::printf(" %9.3e / %-7.3f", r->plant.stats.max_abs_error_window,
                  r->plant.stats.peak_abs_u);
    std::printf("\n");
    for (const ip::Result* r : {&fs, &od, &ox, &dd, &dx}) {
      ASSERT_TRUE(r->ok()) << p.name << ": " << r->failure;
      EXPECT_EQ(r->plant.stats.steps, 60000) << p.name;
      EXPECT_EQ(r->firmware.axis.safe_state_entries, 0u) << p.name;
      EXPECT_LE(r->plant.stats.max_abs_error_window, kTailLimit) << p.name;
      EXPECT_LE(r->plant.stats.peak_abs_u, kULimit) << p.name;
    }
    worst_dd = std::max(worst_dd, dd.plant.stats.max_abs_error_window);
    worst_dx = std::max(worst_dx, dx.plant.stats.max_abs_error_window);
  }
  std::printf("filtered difference, worst over the box: double %.3e m, fixed %.3e m\n", worst_dd,
              worst_dx);
}

// The SENSOR frame's velocity field carries noise (0.1 m/s rms, inside the plausibility range):
// the estimator sets' runs are the same to the byte, the full-state set's is not. The bus carries
// the full hydraulic sensor set here (the estimator sets' own leaves the velocity off the bus,
// so the noise would not even be sent: test_sil_sensor_set).
TEST(SilObserver, TheSensorVelocityFieldIsNotRead) {
  auto csv_of = [](const std::string& params, double noise) {
    std::FILE* f = std::tmpfile();
    EXPECT_NE(f, nullptr);
    ip::Settings set;
    set.sensor_set = "hydraulic";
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
  for (const char* set : {"hydraulic_observer_1khz", "hydraulic_difference_1khz"}) {
    const std::string quiet = csv_of(set, 0.0);
    const std::string noisy = csv_of(set, 0.1);
    EXPECT_GT(quiet.size(), 20000u * 20u);
    EXPECT_TRUE(quiet == noisy) << set << ": the run changed with the velocity field";
  }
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
  std::printf("%-8s %-20s %-20s %-20s %-20s %-20s\n", "q", "full state (double)",
              "observer (double)", "observer (fixed)", "difference (double)", "difference (fixed)");
  double worst_fs = 0, worst_od = 0, worst_ox = 0, worst_dd = 0, worst_dx = 0;
  int met_fs = 0, met_od = 0, met_dd = 0, met_dx = 0;
  for (const auto& p : box_points()) {
    const ip::Result fs = run(p, "hydraulic_1khz", "double", set);
    const ip::Result od = run(p, "hydraulic_observer_1khz", "double", set);
    const ip::Result ox = run(p, "hydraulic_observer_1khz", "fixed", set);
    const ip::Result dd = run(p, "hydraulic_difference_1khz", "double", set);
    const ip::Result dx = run(p, "hydraulic_difference_1khz", "fixed", set);
    std::printf("%-8s", p.name.c_str());
    for (const ip::Result* r : {&fs, &od, &ox, &dd, &dx})
      std::printf(" %9.3e / %-7.3f", r->plant.stats.max_abs_error_window,
                  r->plant.stats.peak_abs_u);
    std::printf("\n");
    for (const ip::Result* r : {&fs, &od, &ox, &dd, &dx}) {
      ASSERT_TRUE(r->ok()) << p.name << ": " << r->failure;
      EXPECT_EQ(r->firmware.axis.safe_state_entries, 0u) << p.name;
      EXPECT_LE(r->plant.stats.peak_abs_u, kULimit) << p.name;
    }
    worst_fs = std::max(worst_fs, fs.plant.stats.max_abs_error_window);
    worst_od = std::max(worst_od, od.plant.stats.max_abs_error_window);
    worst_ox = std::max(worst_ox, ox.plant.stats.max_abs_error_window);
    met_fs += fs.plant.stats.max_abs_error_window <= kTailLimit;
    met_od += od.plant.stats.max_abs_error_window <= kTailLimit;
    worst_dd = std::max(worst_dd, dd.plant.stats.max_abs_error_window);
    worst_dx = std::max(worst_dx, dx.plant.stats.max_abs_error_window);
    met_dd += dd.plant.stats.max_abs_error_window <= kTailLimit;
    met_dx += dx.plant.stats.max_abs_error_window <= kTailLimit;
  }
  std::printf(
      "worst over the box: full state %.3e m, observer %.3e m (fixed %.3e m); 20 um met "
      "at %d of 9 points with full state, %d of 9 with the observer (double)\n",
      worst_fs, worst_od, worst_ox, met_fs, met_od);
  std::printf(
      "filtered difference: worst over the box %.3e m (fixed %.3e m); 20 um met at %d of 9 "
      "points (double), %d of 9 (fixed)\n",
      worst_dd, worst_dx, met_dd, met_dx);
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
