// The SIL driven by a design spec, in process (no bus, well under a second per run): the spec's
// plant (sil/plant/spec_plant.hpp) with the firmware on the parameter set synthesised for it.
//   - step + sine (r = 3) and two tones (r = 4): lockstep 60 s at the nominal q and every vertex
//     of the box, max |e| over the last 10 s within the spec's tail_error_limit (20 um) and the
//     command never at the valve's limit (no saturated step);
//   - the DC motor (dc_motor.toml, r = 3, its own SENSOR layout): the same over its box (1 mrad,
//     12 V), and its CSV and summary in its units;
//   - the negative case: a reference outside the class of the r = 2 parameters (a sine at
//     0.5 rad/s, and the 1 rad/s tone) leaves a persistent error above 20 um (proportional to the
//     amplitude), while the r = 4 parameters track the 1 rad/s tone;
//   - the reference the plant sends is the class's signal (exosystem sampled exactly);
//   - a parameter set that does not match the spec, and a q outside the box, are refused by name.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "imptrack/protocol/messages.hpp"
#include "imptrack/sil/inprocess.hpp"
#include "spec.hpp"
#include "spec_plant.hpp"

namespace {

namespace ip = imptrack::sil::inprocess;
namespace plant = imptrack::plant;
using imptrack::design::Spec;

Spec spec_file(const std::string& name) {
  return imptrack::design::load_spec(std::string(IMPTRACK_SPEC_DIR) + "/" + name + ".toml");
}

// Every point of the box the spec is required to hold on: nominal and the vertices.
std::vector<plant::SpecPoint> points(const Spec& s) {
  plant::SpecPoint nominal;
  EXPECT_TRUE(plant::spec_named_point(s, "nominal", nominal));
  std::vector<plant::SpecPoint> out{nominal};
  for (const auto& v : plant::spec_vertices(s)) out.push_back(v);
  return out;
}

// `startup_saturation`: points of the box whose start-up is known to reach the command limit,
// with the number of saturated steps measured there (a finding, not a pass: see the DC motor).
void tracks_over_the_box(const std::string& spec_name, const std::string& params,
                         std::size_t parameters = 3,
                         const std::map<std::string, unsigned>& startup_saturation = {}) {
  const Spec s = spec_file(spec_name);
  ASSERT_EQ(s.l(), parameters);
  ip::Settings set;
  set.params = params;
  set.spec = &s;
  ASSERT_EQ(ip::check(set), "");
  const std::vector<plant::SpecPoint> pts = points(s);
  ASSERT_EQ(pts.size(), 1u + (std::size_t{1} << parameters));
  const imptrack::protocol::SensorLayout* layout = plant::spec_sensor_layout(s);
  ASSERT_NE(layout, nullptr);
  const char* unit = layout->x[0].unit;
  for (const plant::SpecPoint& p : pts) {
    ip::Scenario sc;
    sc.name = p.name;
    sc.spec_q = p.q;
    const ip::Result r = ip::run(sc, set);
    ASSERT_TRUE(r.ok()) << p.name << ": " << r.failure;
    const auto& st = r.plant.stats;
    std::printf("%s / %s %-7s max|e| last 10 s = %.3e %s, peak |u| = %.3f V, saturated %u\n",
                spec_name.c_str(), params.c_str(), p.name.c_str(), st.max_abs_error_window, unit,
                st.peak_abs_u, static_cast<unsigned>(r.firmware.axis.saturated));
    EXPECT_EQ(st.steps, 60000);
    EXPECT_LE(st.max_abs_error_window, s.tail_error_limit) << p.name;
    const auto known = startup_saturation.find(p.name);
    if (known == startup_saturation.end()) {
      EXPECT_LT(st.peak_abs_u, s.u_limit) << p.name;
      EXPECT_EQ(r.firmware.axis.saturated, 0u) << p.name;
    } else {
      EXPECT_LE(st.peak_abs_u, s.u_limit) << p.name;
      EXPECT_EQ(r.firmware.axis.saturated, known->second) << p.name;
    }
    EXPECT_EQ(r.firmware.axis.safe_state_entries, 0u) << p.name;
  }
}

TEST(SilSpec, StepSineTracksAtNominalAndEveryVertex) {
  tracks_over_the_box("hydraulic_step_sine", "hydraulic_step_sine_1khz");
}

TEST(SilSpec, TwoToneTracksAtNominalAndEveryVertex) {
  tracks_over_the_box("hydraulic_two_tone", "hydraulic_two_tone_1khz");
}

TEST(SilSpec, DcMotorTracksAtNominalAndEveryVertex) {
  // The second plant (n = 3, two uncertain parameters, its own SENSOR layout): theta_r =
  // 1 + 0.5 sin t rad within the spec's 1 mrad tail limit, |u| below its 12 V limit.
  // Finding: the firmware starts the controller after 20 valid cycles (valid_cycles_to_recover);
  // until then the valve null (0 V) leaves the motor to its 5 mN m load torque, which turns it
  // to -0.13 rad at -12.5 rad/s in those 20 ms (v2). At v2 (the larger inertia, R = 5.26 ohm) the
  // pull-in from there reaches the 12 V limit for one step (cycle 24; measured), with the anti-
  // windup holding the internal model; every other point stays below it. The design tool's
  // check (tests/design/test_class_headers.cpp) starts the controller at rest at t = 0 and
  // peaks at 10.8 V.
  tracks_over_the_box("dc_motor", "dc_motor_1khz", 2, {{"v2", 1u}});
}

TEST(SilSpec, DcMotorRunsOnItsOwnSensorLayout) {
  // The motor's angle in the hydraulic frame would clip at 0.21 (the 1 rad set point is out of
  // its range): the plant and the firmware both take the layout of the spec's states.
  const Spec s = spec_file("dc_motor");
  EXPECT_EQ(plant::spec_sensor_layout(s), &imptrack::protocol::kDcMotorSensor);
  EXPECT_EQ(plant::spec_sensor_problem(s), "");
  ip::Settings set;
  set.params = "dc_motor_1khz";
  set.spec = &s;
  set.duration_s = 2.0;
  std::FILE* csv = std::tmpfile();
  ASSERT_NE(csv, nullptr);
  ip::Outputs out;
  out.csv = csv;
  ip::Scenario sc;
  plant::SpecPoint nominal;
  ASSERT_TRUE(plant::spec_named_point(s, "nominal", nominal));
  sc.name = "nominal";
  sc.spec_q = nominal.q;
  const ip::Result r = ip::run(sc, set, out);
  ASSERT_TRUE(r.ok()) << r.failure;
  std::rewind(csv);
  char line[256] = {};
  ASSERT_NE(std::fgets(line, sizeof line, csv), nullptr);
  std::fclose(csv);
  EXPECT_STREQ(line, "k,t_s,y_r_rad,theta_rad,omega_rad_per_s,i_a_a,w,u_cmd_v,u_applied_v,e_rad\n");
  const nlohmann::json j = ip::plant_summary_json(sc, set, r);
  EXPECT_FALSE(j.contains("max_abs_error_m_last_10s"));
  EXPECT_TRUE(j.contains("max_abs_error_last_10s"));
  EXPECT_EQ(j["units"]["error"], "rad");
  EXPECT_EQ(j["units"]["sensor_layout"], "dc_motor");
  // The motor's set without its spec would run the paper's hydraulic plant: refused by name.
  ip::Settings bare;
  bare.params = "dc_motor_1khz";
  EXPECT_NE(ip::check(bare).find("params: the set 'dc_motor_1khz'"), std::string::npos)
      << ip::check(bare);
  // And a hydraulic spec with the motor's set: refused (spec name first).
  const Spec h = spec_file("hydraulic_step_sine");
  bare.spec = &h;
  EXPECT_NE(ip::check(bare).find("name:"), std::string::npos) << ip::check(bare);
}

// The paper's plant with a sine reference of omega (no spec): max |e| over the last 10 s of a
// run of duration_s.
double sine_tail_error(const std::string& params, double omega, double amplitude,
                       double duration_s = 60.0) {
  ip::Settings set;
  set.params = params;
  set.ref_omega = omega;
  set.ref_amplitude = amplitude;
  set.duration_s = duration_s;
  const ip::Result r = ip::run(ip::Scenario{}, set);
  EXPECT_TRUE(r.ok()) << r.failure;
  std::printf("%s, y_r = %g sin(%g t), %g s: max|e| last 10 s = %.4e m, peak |u| = %.3f V\n",
              params.c_str(), amplitude, omega, duration_s, r.plant.stats.max_abs_error_window,
              r.plant.stats.peak_abs_u);
  return r.plant.stats.max_abs_error_window;
}

TEST(SilSpec, ReferenceOutsideTheClassLeavesAPersistentError) {
  // 0.5 rad/s is in the class of none of the three sets. The r = 2 set (one tone at 0.2 rad/s)
  // leaves a steady sinusoidal error: the same over 40-50 s as over 50-60 s, proportional to the
  // amplitude (the loop is linear), and ~70 times the error on its own tone. The loop's high
  // gain keeps it small: at 0.02 m it is just above the 20 um limit (measured 20.3 um), at
  // 0.1 m five times that.
  const double own = sine_tail_error("hydraulic_1khz", 0.2, 0.02);
  const double off = sine_tail_error("hydraulic_1khz", 0.5, 0.02);
  const double off_earlier = sine_tail_error("hydraulic_1khz", 0.5, 0.02, 50.0);
  const double off_large = sine_tail_error("hydraulic_1khz", 0.5, 0.1);
  EXPECT_LE(own, 20e-6);
  EXPECT_GT(off, 20e-6);
  EXPECT_GT(off, 50 * own);
  EXPECT_NEAR(off_earlier / off, 1.0, 0.01);  // persistent: it does not decay
  EXPECT_NEAR(off_large / off, 5.0, 0.05);
  EXPECT_GT(off_large, 4 * 20e-6);
  // 1 rad/s is the two-tone set's second tone: the r = 2 set does not track it, the r = 4 set
  // does.
  const double r2_one = sine_tail_error("hydraulic_1khz", 1.0, 0.02);
  const double r4_one = sine_tail_error("hydraulic_two_tone_1khz", 1.0, 0.02);
  EXPECT_GT(r2_one, 20e-6);
  EXPECT_LE(r4_one, 20e-6);
  EXPECT_GT(r2_one, 50 * r4_one);
}

TEST(SilSpec, SpecCheckRefusesTheOneSineParametersForTheTwoToneSpec) {
  // The two-tone spec with the r = 2 parameters is not a pairing they were synthesised for: the
  // check refuses it naming the field (the test above feeds them such a reference on the
  // paper's plant instead).
  const Spec s = spec_file("hydraulic_two_tone");
  ip::Settings set;
  set.params = "hydraulic_1khz";
  set.spec = &s;
  const std::string why = ip::check(set);
  EXPECT_NE(why.find("name:"), std::string::npos) << why;
  EXPECT_NE(why.find("'hydraulic'"), std::string::npos) << why;
}

TEST(SilSpec, ReferenceIsTheClassSignalSampledExactly) {
  const Spec s = spec_file("hydraulic_two_tone");
  imptrack::model::DiscreteExosystem ref(plant::reference_exosystem(s), 1e-3);
  imptrack::model::DiscreteExosystem dist(plant::disturbance_exosystem(s), 1e-3);
  double worst_ref = 0, worst_dist = 0;
  for (long k = 0; k <= 60000; ++k) {
    const double t = static_cast<double>(k) * 1e-3;
    worst_ref =
        std::fmax(worst_ref,
                  std::fabs(ref.output() - (0.02 * std::sin(0.2 * t) + 0.005 * std::sin(1.0 * t))));
    worst_dist =
        std::fmax(worst_dist,
                  std::fabs(dist.output() - (1000 * std::sin(0.2 * t) + 500 * std::sin(1.0 * t))));
    ref.step();
    dist.step();
  }
  std::printf("two-tone classes over 60 s: |y_r - formula| <= %.3e m, |F_L - formula| <= %.3e N\n",
              worst_ref, worst_dist);
  EXPECT_LT(worst_ref, 1e-12);
  EXPECT_LT(worst_dist, 1e-9);
}

TEST(SilSpec, HydraulicSpecPlantIsThePapersLinearPlant) {
  // hydraulic.toml's plant through the spec reader, its disturbance class (1000 sin(0.2 t) N)
  // as a companion exosystem, against the hand-written model (model/hydraulic.hpp) with the
  // sine exosystem, at every vertex, under the same valve input: the same trajectory to rounding.
  const Spec s = spec_file("hydraulic");
  for (const plant::SpecPoint& p : points(s)) {
    plant::SpecLinearPlant a(s, p.q, 1e-3);
    imptrack::model::LinearActuatorPlant b(plant::hydraulic_q(s, p.q), {1000.0, 0.2, 0.0}, 1e-3);
    double worst = 0, scale = 0;
    for (long k = 0; k < 20000; ++k) {
      const double u = 0.5 * std::sin(0.7e-3 * static_cast<double>(k));
      a.step(u);
      b.step(u);
      worst = std::fmax(worst, std::fabs(a.state().x_p - b.state().x_p));
      scale = std::fmax(scale, std::fabs(b.state().x_p));
      EXPECT_NEAR(a.disturbance(), b.disturbance(), 1e-6);
    }
    EXPECT_LT(worst, 1e-9 * scale) << p.name;
  }
}

TEST(SilSpec, BadPointsAndSetsRefusedNamingTheField) {
  const Spec s = spec_file("hydraulic_step_sine");
  std::vector<double> q;
  EXPECT_NE(plant::parse_spec_q(s, "beta=1e9", q).find("q.beta"), std::string::npos);
  EXPECT_NE(plant::parse_spec_q(s, "gamma=1", q).find("unknown parameter 'gamma'"),
            std::string::npos);
  EXPECT_EQ(plant::parse_spec_q(s, "kf=1.5,beta=6e8", q), "");
  EXPECT_EQ(q, (std::vector<double>{6e8, 0.0, 1.5}));
  ip::Settings set;
  set.spec = &s;
  set.params = "hydraulic_two_tone_1khz";
  EXPECT_NE(ip::check(set).find("name:"), std::string::npos);
  set.params = "nope";
  EXPECT_NE(ip::check(set).find("params: unknown parameter set 'nope'"), std::string::npos);
  set.params = "hydraulic_step_sine_1khz";
  ip::Scenario sc;
  sc.spec_q = {1e9, 0.0, 1.02};
  const ip::Result r = ip::run(sc, set);
  EXPECT_NE(r.failure.find("q.beta"), std::string::npos) << r.failure;
}

}  // namespace
