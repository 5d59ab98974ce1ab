// imptrack-plant's loop (sil/plant/loop.hpp) is generic over the CAN port: here it runs on the
// in-process fake bus, with the firmware's COMMAND frames queued in advance, in lockstep. The
// loop must send REFERENCE(k) and SENSOR(k) per cycle, match COMMAND(k) by its counter, apply it
// (delay 0) to the exact plant, write one CSV row per cycle, and fail naming the first step
// whose COMMAND is missing; on the nonlinear plant (from plant::make_plant) the same, and the
// summary names the model and carries its figures.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <numbers>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "imptrack/hal/fake_can.hpp"
#include "imptrack/model/actuator.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/nonlinear_actuator.hpp"
#include "imptrack/model/plant.hpp"
#include "loop.hpp"
#include "outputs.hpp"
#include "plant_model.hpp"

namespace {

namespace hal = imptrack::hal;
namespace model = imptrack::model;
namespace proto = imptrack::protocol;
using hal::fake::FakeCanBus;
using hal::fake::FakeCanPort;

constexpr long kSteps = 40;
constexpr double kRate = 1000.0;

// The loop's plant: the linear model behind the ActuatorPlant interface.
model::LinearActuatorPlant nominal_actuator() {
  return model::LinearActuatorPlant(model::named_scenarios("nominal")[0].q, {1000.0, 0.2, 0.0},
                                    1.0 / kRate);
}

model::DiscretePlant nominal_plant() {
  const model::StateSpace ss = model::hydraulic_model(model::named_scenarios("nominal")[0].q);
  return model::DiscretePlant(ss.a, ss.b, ss.d, ss.c, 1.0 / kRate, {1000.0, 0.2, 0.0});
}

imptrack::plant::LoopConfig lockstep_config(long steps) {
  imptrack::plant::LoopConfig cfg;
  cfg.mode = imptrack::plant::Mode::kLockstep;
  cfg.bus = "vcan0";
  cfg.rate_hz = kRate;
  cfg.steps = steps;
  cfg.window_start = 0;
  cfg.delay = 0;
  cfg.command_timeout_s = 1e-3;  // the fake bus answers "nothing queued" at once anyway
  cfg.wait_firmware_s = 0;
  return cfg;
}

// COMMAND(k) for k in [0, n), 0.1 V each, queued at the plant's port.
void queue_commands(FakeCanPort& fw, long n) {
  for (long k = 0; k < n; ++k) {
    proto::CommandMsg c;
    c.counter = static_cast<std::uint8_t>(k % proto::kCounterModulo);
    c.sensor_counter = c.counter;
    c.valve_voltage = proto::CommandMsg::kValveVoltage.to_raw(0.1);
    c.state = proto::ControllerState::kRunning;
    proto::Payload p{};
    proto::encode(c, p);
    ASSERT_TRUE(imptrack::sil::send_payload(fw, proto::CommandMsg::kId, p));
  }
}

long count_lines(std::FILE* f) {
  std::rewind(f);
  long n = 0;
  for (int ch; (ch = std::fgetc(f)) != EOF;) n += ch == '\n';
  return n;
}

TEST(PlantLoopOnFakeBus, LockstepMatchesEachCommandAndStepsThePlant) {
  FakeCanBus bus("vcan0", 4 * kSteps);
  FakeCanPort plant_port, fw;
  hal::CanConfig cfg;
  ASSERT_TRUE(plant_port.open(bus, cfg).ok());
  ASSERT_TRUE(fw.open(bus, cfg).ok());
  queue_commands(fw, kSteps);

  model::LinearActuatorPlant dp = nominal_actuator();
  std::FILE* csv = std::tmpfile();
  ASSERT_NE(csv, nullptr);
  imptrack::plant::PlantLoop<FakeCanPort> loop(lockstep_config(kSteps), plant_port, dp, csv);
  const imptrack::plant::LoopResult r = loop.run();

  EXPECT_EQ(r.failure, "");
  EXPECT_EQ(r.stats.steps, kSteps);
  EXPECT_EQ(r.stats.commands_matched, kSteps);
  EXPECT_EQ(r.stats.commands_unmatched, 0);
  EXPECT_EQ(r.stats.sensor_frames, kSteps);
  EXPECT_EQ(r.stats.send_failures, 0);
  EXPECT_EQ(r.stats.n_window, kSteps);
  EXPECT_DOUBLE_EQ(r.stats.peak_abs_u, proto::CommandMsg::kValveVoltage.to_physical(
                                           proto::CommandMsg::kValveVoltage.to_raw(0.1)));
  EXPECT_EQ(count_lines(csv), kSteps);
  std::fclose(csv);

  // The plant saw the command of every cycle: the same plant stepped by hand ends equal (the
  // interface adds nothing to the exact plant's trajectory).
  model::DiscretePlant ref = nominal_plant();
  const double u =
      proto::CommandMsg::kValveVoltage.to_physical(proto::CommandMsg::kValveVoltage.to_raw(0.1));
  for (long k = 0; k < kSteps; ++k) ref.step(u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(dp.discrete().x()(i), ref.x()(i)) << i;
  EXPECT_EQ(dp.state().x_p, ref.x()(0));
  EXPECT_EQ(dp.state().v_p, ref.x()(1));
  EXPECT_EQ(dp.state().p_l, ref.x()(2));

  // On the bus: REFERENCE(k) then SENSOR(k), counters 0, 1, ... modulo 16.
  for (long k = 0; k < kSteps; ++k) {
    for (std::uint32_t id : {proto::ReferenceMsg::kId, proto::SensorMsg::kId}) {
      hal::CanFrame f;
      hal::RxInfo info;
      ASSERT_TRUE(fw.receive(f, info, 0).ok()) << k;
      ASSERT_EQ(f.id, id) << k;
      if (id == proto::SensorMsg::kId) {
        proto::SensorMsg s;
        ASSERT_EQ(proto::decode(f.data.data(), f.len, s), proto::DecodeError::kOk);
        EXPECT_EQ(s.counter, k % proto::kCounterModulo);
      }
    }
  }
}

TEST(PlantLoopOnFakeBus, LockstepFailsAtTheFirstMissingCommand) {
  FakeCanBus bus("vcan0", 4 * kSteps);
  FakeCanPort plant_port, fw;
  hal::CanConfig cfg;
  ASSERT_TRUE(plant_port.open(bus, cfg).ok());
  ASSERT_TRUE(fw.open(bus, cfg).ok());
  queue_commands(fw, 5);
  model::LinearActuatorPlant dp = nominal_actuator();
  imptrack::plant::PlantLoop<FakeCanPort> loop(lockstep_config(kSteps), plant_port, dp, nullptr);
  const imptrack::plant::LoopResult r = loop.run();
  EXPECT_EQ(r.stats.steps, 5);
  EXPECT_EQ(r.stats.timeouts, 1);
  EXPECT_EQ(r.failure, "COMMAND for step 5 not received within 0.0 s");
}

// The same loop on the nonlinear plant, built by the factory the programs use: the plant
// follows the commands as the model stepped by hand does, and the summary names the model and
// carries its chamber, spool and end-stop figures (absent for the linear plant).
TEST(PlantLoopOnFakeBus, RunsTheNonlinearPlantAndTheSummaryCarriesItsFigures) {
  FakeCanBus bus("vcan0", 4 * kSteps);
  FakeCanPort plant_port, fw;
  hal::CanConfig cfg;
  ASSERT_TRUE(plant_port.open(bus, cfg).ok());
  ASSERT_TRUE(fw.open(bus, cfg).ok());
  queue_commands(fw, kSteps);
  imptrack::plant::PlantSpec spec;
  spec.model = imptrack::plant::PlantModel::kNonlinear;
  spec.q = model::named_scenarios("nominal")[0].q;
  spec.disturbance = {1000.0, 0.2, 0.0};
  spec.period_s = 1.0 / kRate;
  const auto plant = imptrack::plant::make_plant(spec);
  ASSERT_STREQ(plant->model_name(), "nonlinear");
  imptrack::plant::PlantLoop<FakeCanPort> loop(lockstep_config(kSteps), plant_port, *plant,
                                               nullptr);
  const imptrack::plant::LoopResult r = loop.run();
  EXPECT_EQ(r.failure, "");
  EXPECT_EQ(r.stats.commands_matched, kSteps);

  model::NonlinearActuatorPlant ref(spec.q, spec.disturbance, spec.period_s);
  const double u =
      proto::CommandMsg::kValveVoltage.to_physical(proto::CommandMsg::kValveVoltage.to_raw(0.1));
  for (long k = 0; k < kSteps; ++k) ref.step(u);
  EXPECT_EQ(plant->state().x_p, ref.state().x_p);
  EXPECT_EQ(plant->state().p_l, ref.state().p_l);
  EXPECT_GT(plant->state().x_p, 0.0);  // 0.1 V moved the piston

  const imptrack::plant::RunInfo info{"n",
                                      spec.q,
                                      "lockstep",
                                      kRate,
                                      0.0,
                                      0,
                                      kSteps,
                                      plant->model_name(),
                                      plant->extremes(),
                                      &spec.nonlinear};
  const nlohmann::json j =
      imptrack::plant::summary_json(info, r.stats, 0, 0, imptrack::sil::RealtimeReport{}, "");
  // the parameters the run used, beside its figures
  const nlohmann::json& par = j.at("nonlinear").at("parameters");
  EXPECT_DOUBLE_EQ(par.at("spool_natural_freq_hz").get<double>(),
                   spec.nonlinear.spool_omega / (2.0 * std::numbers::pi));
  EXPECT_EQ(par.at("supply_pressure_pa").get<double>(), spec.nonlinear.supply_pressure);
  EXPECT_EQ(par.at("breakaway_force_n").get<double>(), spec.nonlinear.stribeck_force);
  EXPECT_EQ(par.at("rk4_substeps").get<int>(), spec.nonlinear.substeps);
  EXPECT_EQ(par.at("effects").at("coulomb_friction").get<bool>(), spec.nonlinear.coulomb_friction);
  EXPECT_EQ(j.at("plant_model"), "nonlinear");
  const nlohmann::json& n = j.at("nonlinear");
  EXPECT_EQ(n.at("p1_min_pa").get<double>(), ref.extremes()->p1_min);
  EXPECT_EQ(n.at("p2_max_pa").get<double>(), ref.extremes()->p2_max);
  EXPECT_LT(n.at("p2_min_pa").get<double>(), n.at("p2_max_pa").get<double>());
  EXPECT_EQ(n.at("spool_limit_time_s").get<double>(), 0.0);
  EXPECT_EQ(n.at("cavitation_time_s").get<double>(), 0.0);
  EXPECT_EQ(n.at("end_stop_contacts").get<long>(), 0);

  model::LinearActuatorPlant lin = nominal_actuator();
  const imptrack::plant::RunInfo linfo{"l", spec.q, "lockstep",       kRate,         0.0,
                                       0,   kSteps, lin.model_name(), lin.extremes()};
  const nlohmann::json jl =
      imptrack::plant::summary_json(linfo, r.stats, 0, 0, imptrack::sil::RealtimeReport{}, "");
  EXPECT_EQ(jl.at("plant_model"), "linear");
  EXPECT_FALSE(jl.contains("nonlinear"));
}

// The CSV row is written with std::to_chars; its bytes must be what the printf format
// "%ld,%.6f,%.9e,%.9e,%.9e,%.9e,%.9e,%.6f,%.6f,%.9e\n" gives (the format the logs and the
// equivalence proofs were written with), for ordinary values, rounding ties, huge and tiny
// magnitudes, signed zeros, infinities and NaNs.
TEST(PlantCsvRow, BytesAreThoseOfThePrintfFormat) {
  const auto via_printf = [](const imptrack::plant::CsvRow& r, bool with_u_cmd) {
    char buf[2048];
    if (with_u_cmd) {
      std::snprintf(buf, sizeof buf, "%ld,%.6f,%.9e,%.9e,%.9e,%.9e,%.9e,%.6f,%.6f,%.9e\n", r.k,
                    r.t_s, r.y_r, r.x_p, r.v_p, r.p_l, r.f_l, r.u_cmd, r.u_applied, r.e);
    } else {
      std::snprintf(buf, sizeof buf, "%ld,%.6f,%.9e,%.9e,%.9e,%.9e,%.9e,nan,%.6f,%.9e\n", r.k,
                    r.t_s, r.y_r, r.x_p, r.v_p, r.p_l, r.f_l, r.u_applied, r.e);
    }
    return std::string(buf);
  };
  const auto via_writer = [](const imptrack::plant::CsvRow& r, bool with_u_cmd) {
    char* data = nullptr;
    std::size_t size = 0;
    std::FILE* f = open_memstream(&data, &size);
    imptrack::plant::write_csv_row(f, r, with_u_cmd);
    std::fclose(f);
    std::string out(data, size);
    std::free(data);
    return out;
  };
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double special[] = {0.0,    -0.0,         1.0,         -1.0,      0.5e-6,
                            2.5e-7, 1.0000000005, 1.5e-9,      1e300,     -1e-300,
                            5e-324, 1.7e308,      -1.7e308,    inf,       -inf,
                            nan,    -nan,         123.4567895, 0.0000005, 9.9999999995e-3};
  std::mt19937_64 rng(20261225);
  std::uniform_real_distribution<double> mant(-10.0, 10.0);
  std::uniform_int_distribution<int> expo(-12, 8);
  long rows = 0;
  for (int i = 0; i < 20000; ++i) {
    double v[9];
    for (double& x : v) {
      x = (i % 7 == 0) ? special[rng() % std::size(special)]
                       : mant(rng) * std::pow(10.0, expo(rng));
    }
    const imptrack::plant::CsvRow r{static_cast<long>(rng() % 100000000) - (i % 2 ? 0 : 50),
                                    v[0],
                                    v[1],
                                    v[2],
                                    v[3],
                                    v[4],
                                    v[5],
                                    v[6],
                                    v[7],
                                    v[8]};
    for (const bool with_u_cmd : {true, false}) {
      ASSERT_EQ(via_writer(r, with_u_cmd), via_printf(r, with_u_cmd)) << "row " << i;
      ++rows;
    }
  }
  EXPECT_EQ(rows, 40000);
}

}  // namespace
