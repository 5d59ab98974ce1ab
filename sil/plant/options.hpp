// imptrack-plant's command line: the options, their ranges (one table for --help and the
// checks) and the checks that run before anything is opened.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "imptrack/sil/cli.hpp"
#include "imptrack/sil/runtime.hpp"
#include "nonlinear_options.hpp"

namespace imptrack::plant {

struct Options {
  std::string bus = "vcan0";
  std::string scenario = "nominal";
  std::string q_text;  // "beta,ktp,kf"
  std::string name;
  double rate_hz = 1000.0;
  double duration_s = 60.0;
  int delay = 1;
  bool realtime = false;
  double time_scale = 1.0;   // realtime: wall-clock seconds per simulated second
  bool sync_frames = false;  // paced by the firmware's STATUS after a SYNC frame
  double cycle_timeout_s = 0.05;
  std::string csv_path;
  std::string summary_path;
  double command_timeout_s = 5.0;
  double wait_firmware_s = 10.0;
  double ref_amplitude = 0.02, ref_omega = 0.2;
  std::string disturbance_text = "1000,0.2,0";
  double u_limit = 10.0;
  std::uint64_t noise_seed = 0;
  double noise_position = 0.0, noise_velocity = 0.0, noise_pressure = 0.0;
  double pressure_offset = 0.0;      // Pa: the transducers' zero error in the measured P_L
  double position_resolution = 0.0;  // m: the position sensor's step (0: the SENSOR signal's LSB)
  std::string sensor_set;            // SENSOR layout sent (empty: the plant's own)
  double window_s = 10.0;
  int substeps = 10;
  std::string on_command_loss = "zero";  // realtime: hold | zero
  int command_loss_periods = 5;
  std::string list_spec;         // --list: print scenarios and exit
  std::string plant = "linear";  // linear | nonlinear
  NonlinearOptions nonlinear;    // the nonlinear plant's options (nonlinear_options.hpp)
  bool linearize = false;        // write the nonlinear model's Jacobian and exit
  std::string json_path;         // --linearize output
  std::string spec_path;         // --spec: a design spec's linear plant and classes
};

// Allowed ranges: one table for --help and for the checks.
namespace lim {
using imptrack::sil::Range;
constexpr Range kRate{1.0, 1e5, "Hz"};
constexpr Range kDuration{1e-3, 1e6, "s"};
constexpr Range kTimeScale{0.01, 1000.0, ""};
constexpr Range kCycleTimeout{1e-3, 10.0, "s"};
constexpr Range kCommandTimeout{1e-3, 3600.0, "s"};
constexpr Range kWaitFirmware{0.0, 3600.0, "s"};
constexpr Range kRefAmplitude{0.0, 0.2, "m"};  // SENSOR's position range is +-0.2097 m
constexpr Range kOmega{0.0, 1000.0, "rad/s"};
constexpr Range kForce{0.0, 1e5, "N"};
constexpr Range kForceOffset{-1e5, 1e5, "N"};
constexpr Range kULimit{1e-3, 16.38, "V"};      // COMMAND's ValveVoltage range is +-16.384 V
constexpr Range kNoisePosition{0.0, 0.2, "m"};  // beyond a signal's range noise is meaningless
constexpr Range kNoiseVelocity{0.0, 0.8, "m/s"};
constexpr Range kNoisePressure{0.0, 1.6e7, "Pa"};
constexpr Range kPressureOffset{-1.6e7, 1.6e7, "Pa"};
constexpr Range kPositionResolution{0.0, 0.01, "m"};
constexpr Range kWindow{0.0, 1e6, "s"};
constexpr Range kSubsteps{1, 100, ""};
constexpr Range kCommandLossPeriods{1, 1e6, ""};
constexpr Range kListCount{1, 1e6, "scenarios"};
// Explicit q: up to ten times outside the box of Table 2 (beyond, the model is not the paper's
// actuator any more and its exponential over a period can overflow).
constexpr double kQFactor = 10.0;
}  // namespace lim

// Every option on `app` (the launch options are the runtime's, added by the caller).
void add_options(CLI::App& app, Options& o);

// Every option checked before anything is opened; exits 2 with one line on the first bad one.
void validate(const Options& o, const CLI::App& app, const imptrack::sil::Checker& ck);

// N comma-separated finite numbers (--q, --disturbance); exits 2 naming `what` otherwise.
std::vector<double> parse_list(const std::string& text, std::size_t n, const char* what,
                               const imptrack::sil::Checker& ck);

}  // namespace imptrack::plant
