// imptrack-plant's outputs: what a run counts, the signals CSV (one row per control cycle) and
// the scenario summary JSON, both written all or nothing (imptrack::sil::OutputFile).
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "imptrack/model/actuator.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/nonlinear_actuator.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/sil/cli.hpp"
#include "imptrack/sil/runtime.hpp"

namespace imptrack::plant {

// What one run counted (the summary's figures).
struct Stats {
  long steps = 0;
  long sensor_frames = 0;
  long command_frames = 0;      // valid COMMAND frames received
  long commands_matched = 0;    // answered the SENSOR of this cycle
  long commands_unmatched = 0;  // valid but for another cycle (late or duplicated)
  long command_bad = 0;         // CRC or length errors
  long foreign_frames = 0;
  long timeouts = 0;  // lockstep: COMMAND(k) missing after the timeout
  long send_failures = 0;
  long fault_resets = 0;         // supervisor role: EnableRequest pulses after a firmware fault
  long command_loss_events = 0;  // realtime: reactions to missing commands
  long fw_fault_commands = 0;    // COMMAND frames reporting the Fault state
  long cycle_timeouts = 0;       // sync frames: no STATUS closing the cycle within the timeout
  long status_bad = 0;           // sync frames: STATUS frames failing length or CRC
  double max_abs_error_window = 0.0, sum_sq_window = 0.0;
  long n_window = 0;
  double peak_abs_u = 0.0;
};

// One CSV row: the signals at the start of cycle k and the command of the period.
struct CsvRow {
  long k;
  double t_s, y_r, x_p, v_p, p_l, f_l;
  double u_cmd;  // NaN: none received (yet)
  double u_applied;
  double e;
};

// The CSV's first line: the hydraulic columns (k,t_s,y_r_m,x_p_m,...) for the hydraulic layout,
// else the layout's state names and units (k,t_s,y_r_rad,theta_rad,omega_rad_per_s,i_a_a,w,...).
std::string csv_header(const protocol::SensorLayout& layout);
void write_csv_header(std::FILE* f,
                      const protocol::SensorLayout& layout = protocol::kHydraulicSensor);
// with_u_cmd false (realtime, where the period's command is not known when the row is
// written): the u_cmd column says "nan".
void write_csv_row(std::FILE* f, const CsvRow& r, bool with_u_cmd);

// The sensors' error models, applied by the plant's SENSOR encoder to the states 0, 1, 2 in the
// layout's units (all 0: exact up to the signals' LSBs). Noise draws come from the loop's seed.
struct SensorModel {
  double noise_position = 0.0, noise_velocity = 0.0, noise_pressure = 0.0;  // standard deviations
  double pressure_offset = 0.0;      // state 2's zero error (the hydraulic P_L: Pa)
  double position_resolution = 0.0;  // state 0 rounded to a multiple of this (0: not rounded)
};

// The summary's settings part: what was run.
struct RunInfo {
  std::string name;
  model::Q q;
  const char* mode;  // "lockstep" | "realtime" | "sync-frames"
  double rate_hz;
  double time_scale;  // 0 unless realtime
  int delay_samples;  // -1 in realtime
  long steps_requested;
  const char* plant_model = "linear";                 // "linear" | "nonlinear"
  const model::ActuatorExtremes* extremes = nullptr;  // the nonlinear plant's figures
  // the nonlinear plant's parameters and switches, written with its figures (null: not known)
  const model::ElectroHydraulicParams* nonlinear = nullptr;
  const protocol::SensorLayout* layout = nullptr;  // null: the hydraulic one
  SensorModel sensors{};
};

// The summary JSON (the error keys and "units" by the layout: summary_json in outputs.cpp);
// "status" is "ok" or "failed" with "reason" (failure non-empty); "sensors": the sensor set
// sent and, per state, whether it is on the bus and its error model;
// "plant_model", and for a plant with chambers "nonlinear": chamber pressure ranges, time with
// the spool at its stroke limit, time at the cavitation clamp, end-stop contacts, and
// "parameters": the model's parameters and switches as run (nonlinear_params_json).
nlohmann::json summary_json(const RunInfo& run, const Stats& st, std::uint32_t kernel_drops,
                            std::int64_t grid_overruns,
                            const imptrack::sil::RealtimeReport& realtime,
                            const std::string& failure);

// The nonlinear plant's parameters and switches (SI units; the spool's frequency in Hz), as
// summary.json's "nonlinear"."parameters": what a run on that plant was run with.
nlohmann::json nonlinear_params_json(const model::ElectroHydraulicParams& p);

// All or nothing: the CSV of a failed run is removed, a complete one committed; the summary is
// committed either way. Returns the exit code (kExitRunFailed on a failure or a write error).
int commit_outputs(imptrack::sil::OutputFile& csv, imptrack::sil::OutputFile& summary,
                   const nlohmann::json& j, bool failed);

}  // namespace imptrack::plant
