// The in-process SIL: one lockstep scenario, plant and firmware in one thread, no kernel.
//
// The same code as the two-process SIL over a kernel vcan: the plant is plant::PlantLoop
// (sil/plant/loop.hpp, the lockstep period, the supervisor role, the CSV rows), the firmware is
// app::Node in lockstep mode over app::Axis (codec, E2E, supervision, controller step, encode),
// built by the same setup as imptrack-fw-sil (imptrack/sil/firmware_setup.hpp). Only the bus
// differs: hal::inprocess (fixed queues, simulated time, the plant's blocking wait for
// COMMAND(k) pumps the node's non-blocking drain()). The firmware's boot-up STATUS is at
// simulated time 0 and cycle k starts at (k + 1) / rate_hz; every frame is 135 us after the one
// before (hal::inprocess::Bus). sil/inprocess/README.md says why the result is bit-identical to
// the vcan lockstep and how that is proven.
//
// run() is reentrant (no global or static state; everything lives in the call) and
// deterministic: its result and outputs depend on nothing but its arguments. It allocates per
// call (the plant's matrices, the result strings), never per frame.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "imptrack/app/config.hpp"
#include "imptrack/app/node.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/plant.hpp"
#include "loop.hpp"         // sil/plant: plant::LoopResult, plant::Stats
#include "plant_model.hpp"  // sil/plant: plant::PlantModel, the one plant factory

namespace imptrack::sil::inprocess {

struct Scenario {
  std::string name = "nominal";
  model::Q q = model::kQNominal;
  model::SineDisturbance disturbance{};  // imptrack-plant's --disturbance default
  // With Settings::spec: the point of the spec's box (in the order of its parameters; q and
  // disturbance above unused).
  std::vector<double> spec_q;
};

// imptrack-plant's and imptrack-fw-sil's lockstep options, with their defaults. check() gives
// the allowed ranges.
struct Settings {
  plant::PlantModel plant_model = plant::PlantModel::kLinear;  // built by plant::make_plant
  model::ElectroHydraulicParams nonlinear{};  // the nonlinear plant's parameters and switches
  double rate_hz = 1000.0;                    // must be the generated parameters' rate (1000 Hz)
  double duration_s = 60.0;
  double window_s = 10.0;        // error statistics over the last window_s
  int delay = 1;                 // 0 | 1 samples
  std::string arith = "double";  // double | float | fixed
  double ref_amplitude = 0.02, ref_omega = 0.2;
  double u_limit = 10.0;  // with a spec: the spec's target.u_limit instead
  std::uint64_t noise_seed = 0;
  double noise_position = 0.0, noise_velocity = 0.0, noise_pressure = 0.0;
  double pressure_offset = 0.0;      // the load pressure's zero error (Pa)
  double position_resolution = 0.0;  // the position sensor's resolution (m; 0: the LSB only)
  // The SENSOR layout on the bus, for plant and firmware alike (empty: the parameter set's own;
  // imptrack/sil/sensor_set.hpp). A set needing a signal it lacks refuses to start (FAULT).
  std::string sensor_set;
  int status_every = 100;  // firmware: cycles per STATUS heartbeat (0: none)
  // The firmware's compiled-in parameter set (imptrack/sil/firmware_setup.hpp, kParamSets).
  std::string params = "hydraulic_1khz";
  // A design spec (not owned; null: the paper's plant with the sine reference above): its
  // linear plant at Scenario::spec_q with its disturbance class, and its reference class
  // (ref_amplitude and ref_omega unused). The parameter set must match it (spec_mismatch).
  const design::Spec* spec = nullptr;
};

// Optional outputs, written while the run goes (null: not written). The caller owns the files
// (open, all-or-nothing commit; see imptrack::sil::OutputFile).
struct Outputs {
  std::FILE* csv = nullptr;          // plant signals CSV (header + one row per step)
  std::FILE* candump_log = nullptr;  // every frame, candump -L format, simulated time
  const char* interface = "vcan0";   // the interface named in the log
  std::int64_t log_t0_ns = 0;        // simulated time of the firmware's boot-up (log offset)
};

// The firmware's counters (what imptrack-fw-sil --stats reports).
struct FirmwareResult {
  app::NodeCounters node{};
  app::AxisCounters axis{};        // axis.safe_state_entries: entries into the safe state
  int final_state = 0;             // protocol::ControllerState
  int fault_code = 0;              // app::FaultCode
  std::uint32_t kernel_drops = 0;  // frames the firmware's port dropped (queue full)
};

struct Result {
  plant::LoopResult plant;  // plant.stats: max |e| in the window, peak |u|, frame counts, ...
  FirmwareResult firmware;
  long steps_requested = 0;
  std::uint32_t plant_kernel_drops = 0;
  std::uint64_t frames = 0;      // frames on the bus
  std::int64_t end_time_ns = 0;  // simulated time of the last frame (log_t0_ns included)
  std::string failure;           // empty: the run completed every step
  // The nonlinear plant's figures (chamber pressures, spool at its stroke limit, cavitation,
  // end-stop contacts); has_extremes false for the linear plant, which has no chambers.
  bool has_extremes = false;
  model::ActuatorExtremes extremes{};
  bool ok() const { return failure.empty(); }
};

// Empty when the settings are valid (with a spec: the parameter set matches it and the bus can
// carry its plant), else one line naming the field and its allowed range.
std::string check(const Settings& s);

// Non-empty for valid settings whose firmware will refuse to start (FAULT 0x6330, the null
// command): the parameter set needs a SENSOR signal the sensor set lacks, named here.
std::string sensor_set_refusal(const Settings& s);

// One scenario in lockstep. Invalid settings: a Result with failure set and nothing written.
Result run(const Scenario& scenario, const Settings& settings, const Outputs& outputs = {});

// The outputs' JSON, the same fields as the vcan path: the plant's summary (imptrack-plant
// --summary, plus "bus": "inprocess") and the firmware's stats (imptrack-fw-sil --stats).
nlohmann::json plant_summary_json(const Scenario& scenario, const Settings& settings,
                                  const Result& r);
nlohmann::json firmware_stats_json(const Settings& settings, const Result& r);

}  // namespace imptrack::sil::inprocess
