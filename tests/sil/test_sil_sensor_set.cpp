// Sensor sets and sensor models in the SIL path, in process (the firmware's Node and Axis, the
// plant's loop and SENSOR encoder):
//   - the estimator sets run on the hydraulic sensor set without velocity (their default): the
//     SENSOR frames carry nothing in the velocity's bits, and the run is the same to the byte as
//     on the full sensor set;
//   - a full-state set on that sensor set refuses to start: FAULT 0x6330, the null command for
//     the whole run, said before the run (sensor_set_refusal);
//   - bad sensor sets and sensor-model values are refused naming the field;
//   - realistic sensors (position resolution 1 um with 0.5 um rms noise, a 0.2 MPa load-pressure
//     zero error with 20 kPa rms noise) at the nominal q and the 8 vertices, 60 s, on the linear
//     and the nonlinear plant: the figures of the three sets side by side; asserted on the
//     linear plant that every set meets 20 um / 10 V; on the nonlinear plant that every run
//     completes without the safe state within 10 V and that the observer meets 20 um (the
//     shipped observer's bandwidth is chosen for this: docs/output-feedback.md, "Observer
//     designs under sensor noise"; full state and the difference miss there already with exact
//     sensors).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "imptrack/app/config.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/sil/inprocess.hpp"

namespace {

namespace ip = imptrack::sil::inprocess;
namespace model = imptrack::model;
namespace protocol = imptrack::protocol;

constexpr double kTailLimit = 20e-6;  // m
constexpr double kULimit = 10.0;      // V

std::string read_all(std::FILE* f) {
  std::string text;
  std::rewind(f);
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) text.append(buf, n);
  std::fclose(f);
  return text;
}

struct SilRun {
  ip::Result r;
  std::string csv, log;
};

SilRun run_point(const model::Scenario& p, ip::Settings set, bool outputs = false) {
  EXPECT_EQ(ip::check(set), "");
  ip::Scenario sc;
  sc.name = p.name;
  sc.q = p.q;
  ip::Outputs o;
  if (outputs) {
    o.csv = std::tmpfile();
    o.candump_log = std::tmpfile();
  }
  SilRun out;
  out.r = ip::run(sc, set, o);
  if (outputs) {
    out.csv = read_all(o.csv);
    out.log = read_all(o.candump_log);
  }
  return out;
}

// The payloads of the SENSOR frames in a candump -L log, as the 64-bit little-endian word.
std::vector<std::uint64_t> sensor_words(const std::string& log) {
  std::vector<std::uint64_t> w;
  std::istringstream in(log);
  std::string t, iface, frame;
  while (in >> t >> iface >> frame) {
    if (frame.rfind("101#", 0) != 0) continue;
    const std::string hex = frame.substr(4);
    std::uint64_t v = 0;
    for (std::size_t i = 0; i + 1 < hex.size(); i += 2) {
      v |= static_cast<std::uint64_t>(std::stoul(hex.substr(i, 2), nullptr, 16)) << (4 * i);
    }
    w.push_back(v);
  }
  return w;
}

constexpr std::uint64_t kVelocityBits = ((std::uint64_t{1} << 13) - 1) << 34;  // bits 34..46

TEST(SilSensorSet, EstimatorSetsRunWithoutTheVelocityOnTheBus) {
  for (const char* params : {"hydraulic_observer_1khz", "hydraulic_difference_1khz"}) {
    SCOPED_TRACE(params);
    ip::Settings set;
    set.params = params;
    set.duration_s = 10.0;
    set.arith = "fixed";
    const SilRun own = run_point({"nominal", model::kQNominal}, set, true);
    set.sensor_set = "hydraulic";
    const SilRun full = run_point({"nominal", model::kQNominal}, set, true);
    ASSERT_TRUE(own.r.ok()) << own.r.failure;
    ASSERT_TRUE(full.r.ok()) << full.r.failure;
    EXPECT_EQ(own.r.firmware.fault_code, 0);
    EXPECT_EQ(own.r.firmware.axis.safe_state_entries, 0u);
    const auto ow = sensor_words(own.log), fw = sensor_words(full.log);
    ASSERT_EQ(ow.size(), 10000u);
    ASSERT_EQ(fw.size(), 10000u);
    std::size_t own_velocity = 0, full_velocity = 0;
    for (std::uint64_t w : ow) own_velocity += (w & kVelocityBits) != 0;
    for (std::uint64_t w : fw) full_velocity += (w & kVelocityBits) != 0;
    EXPECT_EQ(own_velocity, 0u) << "a velocity was sent on the sensor set without it";
    EXPECT_GT(full_velocity, 5000u) << "the full sensor set sent no velocity";
    EXPECT_GT(own.csv.size(), 10000u * 20u);
    EXPECT_TRUE(own.csv == full.csv) << "the run changed with the velocity on the bus";
    EXPECT_FALSE(own.log == full.log);
  }
}

TEST(SilSensorSet, AFullStateSetRefusesTheSensorSetWithoutVelocity) {
  ip::Settings set;
  set.params = "hydraulic_1khz";
  EXPECT_EQ(ip::sensor_set_refusal(set), "");
  set.sensor_set = "hydraulic_position_pressure";
  EXPECT_EQ(ip::sensor_set_refusal(set),
            "parameters 'hydraulic_1khz' need v_p, which the sensor set "
            "'hydraulic_position_pressure' does not provide: the firmware refuses to start "
            "(fault 0x6330)");
  set.duration_s = 5.0;
  const SilRun r = run_point({"nominal", model::kQNominal}, set);
  ASSERT_TRUE(r.r.ok()) << r.r.failure;  // the plant runs; the firmware holds the null command
  EXPECT_EQ(r.r.firmware.fault_code, static_cast<int>(imptrack::app::FaultCode::kSensorLayout));
  EXPECT_EQ(r.r.firmware.final_state, static_cast<int>(protocol::ControllerState::kFault));
  EXPECT_EQ(r.r.plant.stats.peak_abs_u, 0.0);
  EXPECT_GT(r.r.plant.stats.fw_fault_commands, 4000);
}

TEST(SilSensorSet, BadSensorSetsAndSensorModelsNameTheField) {
  ip::Settings set;
  set.sensor_set = "lvdt";
  EXPECT_EQ(ip::check(set),
            "sensor_set: 'lvdt': unknown sensor set; known: hydraulic [x_p, v_p, P_L]; "
            "hydraulic_position_pressure [x_p, (v_p), P_L]; dc_motor [theta, omega, i_a]");
  set.sensor_set = "dc_motor";
  EXPECT_EQ(ip::check(set),
            "sensor_set: 'dc_motor' carries the states [theta, omega, i_a], the plant's are "
            "[x_p, v_p, P_L] (sensor set 'hydraulic')");
  set.sensor_set.clear();
  set.pressure_offset = 1e9;
  EXPECT_EQ(ip::check(set).rfind("pressure_offset: must be a finite number in [", 0), 0u);
  set.pressure_offset = 0.0;
  set.position_resolution = -1e-6;
  EXPECT_EQ(ip::check(set).rfind("position_resolution: must be a finite number in [0, ", 0), 0u);
}

// The realistic sensors of the header comment.
ip::Settings realistic_sensors(const char* params, bool nonlinear) {
  ip::Settings set;
  set.params = params;
  set.position_resolution = 1e-6;
  set.noise_position = 0.5e-6;
  set.pressure_offset = 2e5;
  set.noise_pressure = 2e4;
  set.noise_seed = 11;
  if (nonlinear) set.plant_model = imptrack::plant::PlantModel::kNonlinear;
  return set;
}

void sensor_model_table(bool nonlinear) {
  std::vector<model::Scenario> pts{{"nominal", model::kQNominal}};
  for (const auto& v : model::box_vertices()) pts.push_back(v);
  const char* sets[] = {"hydraulic_1khz", "hydraulic_observer_1khz", "hydraulic_difference_1khz"};
  std::printf(
      "%s plant, sensors: 1 um resolution + 0.5 um rms, P_L offset 0.2 MPa + 20 kPa rms; "
      "max |e| last 10 s (m) / peak |u| (V)\n",
      nonlinear ? "nonlinear" : "linear");
  std::printf("%-8s %-22s %-22s %-22s\n", "q", "full state", "observer", "difference");
  double worst[3] = {0, 0, 0};
  int met[3] = {0, 0, 0};
  for (const auto& p : pts) {
    std::printf("%-8s", p.name.c_str());
    for (int i = 0; i < 3; ++i) {
      const SilRun r = run_point(p, realistic_sensors(sets[i], nonlinear));
      std::printf(" %9.3e / %-9.3f", r.r.plant.stats.max_abs_error_window,
                  r.r.plant.stats.peak_abs_u);
      ASSERT_TRUE(r.r.ok()) << p.name << " " << sets[i] << ": " << r.r.failure;
      EXPECT_EQ(r.r.plant.stats.steps, 60000) << p.name << " " << sets[i];
      EXPECT_EQ(r.r.firmware.axis.safe_state_entries, 0u) << p.name << " " << sets[i];
      EXPECT_LE(r.r.plant.stats.peak_abs_u, kULimit) << p.name << " " << sets[i];
      const double e = r.r.plant.stats.max_abs_error_window;
      worst[i] = std::max(worst[i], e);
      met[i] += e <= kTailLimit;
      // Linear plant: every set meets the requirement. On the nonlinear plant full state and
      // the difference miss it with exact sensors already (they hunt with the seals'
      // friction); the observer meets it.
      if (!nonlinear || i == 1) {
        EXPECT_LE(e, kTailLimit) << p.name << " " << sets[i];
      }
    }
    std::printf("\n");
  }
  std::printf(
      "worst over the box: full state %.3e m (20 um met at %d of 9), observer %.3e m (%d "
      "of 9), difference %.3e m (%d of 9)\n",
      worst[0], met[0], worst[1], met[1], worst[2], met[2]);
}

TEST(SilSensorSet, RealisticSensorsLinearPlant) { sensor_model_table(false); }
TEST(SilSensorSet, RealisticSensorsNonlinearPlant) { sensor_model_table(true); }

}  // namespace
