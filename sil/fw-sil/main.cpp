// imptrack-fw-sil: the firmware application on the SocketCAN HAL backend, for SIL.
//
// The control cycle is firmware/include/imptrack/app/axis.hpp, the run-time that schedules it is
// firmware/include/imptrack/app/node.hpp (the same code the PIL image and a board run), the
// parameters come from the design tool's generated headers (imptrack/params/*.hpp; --params
// selects one, default hydraulic_1khz; --spec checks it against the spec the plant runs),
// and the bus is a real kernel CAN interface. This program only maps its options onto the
// node's configuration, opens the port, runs the node on the POSIX clocks and writes the
// counters. Modes (app::NodeMode; the node's header says what each does):
//   lockstep  (default) event-driven: every SENSOR frame is answered by one COMMAND at once;
//             the plant advances only when the command has arrived.
//   realtime  a cycle per period on the wall clock, in one of two synchronisations (--sync):
//     sensor  (default) triggered by the SENSOR frame's arrival, with a watchdog of
//             --timeout-periods (1.5) periods, then one no-new-data cycle per period. Two clocks
//             never beat against each other, and a lost sensor is still seen within N+0.5
//             periods.
//     timer   free-running CLOCK_MONOTONIC absolute deadlines at the control rate: each cycle
//             drains the receive queue and answers the newest SENSOR. Two unsynchronised clocks:
//             cycles without a new sample and samples lost by overwriting happen whenever the
//             phases drift across each other (and all the time on a host with wake-up jitter).
//   frame     (--sync frame, without --realtime) paced by the bus: one cycle per SYNC frame, each
//             closed by a STATUS frame carrying the SYNC's counter, so the plant can run on plant
//             time at whatever speed the host allows (the SIL fault campaign in the TCG VM). A
//             wall-clock watchdog (--sync-timeout) enters the safe state when SYNC stops.
//   Overruns (reported in STATUS and --stats): sensor sync counts a SENSOR whose cycle starts
//   more than one period after its kernel receive timestamp; timer sync counts skipped deadlines.
// Exits on SIGTERM/SIGINT, or when no frame arrived for --idle-timeout seconds, writing its
// counters as JSON (--stats).
#include <cstdio>
#include <cstring>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "imptrack/app/axis.hpp"
#include "imptrack/app/node.hpp"
#include "imptrack/hal/clock.hpp"
#include "imptrack/hal/socketcan.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"
#include "imptrack/sil/cli.hpp"
#include "imptrack/sil/firmware_setup.hpp"
#include "imptrack/sil/param_spec.hpp"
#include "imptrack/sil/runtime.hpp"
#include "imptrack/sil/sensor_set.hpp"

namespace {

namespace hp = imptrack::params::hydraulic_1khz;
namespace hal = imptrack::hal;
namespace fw = imptrack::sil::firmware;

// The node's options (shared with the in-process SIL: imptrack/sil/firmware_setup.hpp) and
// this program's own.
struct Options : fw::NodeOptions {
  std::string bus = "vcan0";
  std::string arith = "double";
  std::string stats_path;
  std::string params = fw::kDefaultParamSet;
  bool list_params = false;
  std::string spec_path;
  std::string sensor_set;  // --sensor-set (empty: the parameter set's layout)
  const imptrack::protocol::SensorLayout* bus_layout = nullptr;  // the layout decoded (checked)
};

// params: ControllerParams, or fw::ObserverParams for a set with the estimator stage.
template <class Params, std::size_t R>
int run(const Options& opt, const Params& params, const imptrack::Scaling<3, R>& scaling,
        imptrack::sil::OutputFile& stats, imptrack::sil::LaunchOptions& launch,
        const imptrack::sil::RealtimeReport& realtime) {
  using AxisT = fw::AxisFor<Params>;
  typename AxisT::Ctrl ctrl;
  if (const auto st = fw::make_controller(params, ctrl); st != imptrack::ParamCheck::kOk) {
    std::fprintf(stderr, "imptrack-fw-sil: parameters rejected: %s\n", imptrack::to_string(st));
    return imptrack::sil::kExitRunFailed;  // the build's own parameters: not the user's input
  }
  const fw::ParamSet set = fw::on_sensor_set(*fw::find_param_set(opt.params), *opt.bus_layout);
  AxisT axis = fw::make_axis(ctrl, params, scaling, fw::supervisor_config(set));
  if (axis.fault() == imptrack::app::FaultCode::kSensorLayout) {
    // The node still runs and says so on the bus (STATUS: FAULT, 0x6330), as a board would.
    std::fprintf(stderr,
                 "imptrack-fw-sil: parameters '%s' need a SENSOR signal the layout '%s' does not "
                 "provide: refusing to start (fault 0x6330)\n",
                 set.name, set.layout->name);
  }

  hal::SocketCanPort port;
  if (!imptrack::sil::open_can_port(port, imptrack::sil::can_config(opt.bus.c_str()),
                                    "imptrack-fw-sil")) {
    return imptrack::sil::kExitBus;
  }
  port.set_receive_batch(hal::SocketCanPort::kMaxRxBatch);  // the node waits in receive() only

  hal::SystemClock clock;
  imptrack::app::Node<AxisT, hal::SocketCanPort, hal::SystemClock> node(axis, port, clock,
                                                                        fw::node_config(opt));
  node.start();                            // the boot-up STATUS
  launch.signal_ready("imptrack-fw-sil");  // port open, boot-up sent: the loop starts now
  (void)node.serve([] { return imptrack::sil::stop_requested(); });

  fw::StatsInput in;
  in.arith = opt.arith;
  in.mode = opt.sync == "frame" ? "sync-frame" : opt.realtime ? "realtime" : "lockstep";
  in.sync = opt.realtime || opt.sync == "frame" ? opt.sync : "sensor";
  in.node = node.counters();
  in.axis = axis.counters();
  in.final_state = static_cast<int>(axis.state());
  in.fault_code = static_cast<int>(axis.fault());
  in.kernel_drops = port.stats().rx_kernel_drops;
  in.tx_retries = port.stats().tx_retries;
  in.realtime = realtime;
  const nlohmann::json j = fw::stats_json(in);
  std::fprintf(stderr, "imptrack-fw-sil: %s\n", j.dump().c_str());
  std::string err;
  if (stats.is_open() && !imptrack::sil::write_and_commit(stats, j.dump(2) + "\n", err)) {
    std::fprintf(stderr, "imptrack-fw-sil: --stats: %s\n", err.c_str());
    return imptrack::sil::kExitRunFailed;
  }
  return imptrack::sil::kExitOk;
}

namespace lim {
using imptrack::sil::Range;
constexpr Range kRate{1.0, 1e5, "Hz"};
constexpr Range kTimeoutPeriods{1.0, 10.0, "periods"};
constexpr Range kSyncTimeout{1e-3, 60.0, "s"};
constexpr Range kIdleTimeout{0.1, 86400.0, "s"};
constexpr Range kDuration{0.0, 1e6, "s"};
constexpr Range kStatusEvery{0, 1e6, "cycles"};
}  // namespace lim

// Every option checked before the bus is opened; exits 2 with one line on the first bad one.
void validate(const Options& o, const CLI::App& app, const imptrack::sil::Checker& ck) {
  ck.interface("--bus", o.bus);
  ck.real("--rate", o.rate_hz, lim::kRate);
  ck.real("--timeout-periods", o.timeout_periods, lim::kTimeoutPeriods);
  ck.real("--sync-timeout", o.sync_timeout_s, lim::kSyncTimeout);
  ck.real("--idle-timeout", o.idle_timeout_s, lim::kIdleTimeout);
  ck.real("--duration", o.duration_s, lim::kDuration);
  ck.integer("--status-every", o.status_every, lim::kStatusEvery);
  // Options of one mode given in another would be silently ignored: refuse them.
  if (o.realtime && o.sync == "frame") {
    ck.usage("--sync frame is paced by SYNC frames: it excludes --realtime");
  }
  if (!o.realtime && o.sync == "timer") ck.usage("--sync timer applies to --realtime only");
  auto only = [&](const char* opt, bool allowed, const char* mode) {
    if (app.count(opt) > 0 && !allowed)
      ck.usage(std::string(opt) + " applies to " + mode + " only");
  };
  only("--rate", o.realtime, "--realtime");
  only("--duration", o.realtime, "--realtime");
  only("--timeout-periods", o.realtime && o.sync == "sensor", "--realtime --sync sensor");
  only("--sync-timeout", o.sync == "frame", "--sync frame");
}

}  // namespace

int main(int argc, char** argv) {
  using imptrack::sil::with_range;
  const imptrack::sil::Checker ck("imptrack-fw-sil");
  Options opt;
  imptrack::sil::LaunchOptions launch;
  CLI::App app{"imptrack firmware application on SocketCAN (SIL)"};
  app.add_option("--bus", opt.bus, "CAN interface")->capture_default_str();
  app.add_option("--arith", opt.arith, "controller scalar type")
      ->check(CLI::IsMember({"double", "float", "fixed"}))
      ->capture_default_str();
  app.add_flag("--realtime", opt.realtime, "run on absolute deadlines at the control rate");
  app.add_option("--sync", opt.sync,
                 "realtime: cycle triggered by the SENSOR frame with a watchdog (sensor), or by a "
                 "free-running timer (timer); frame (without --realtime): one cycle per SYNC "
                 "frame, a STATUS closing each")
      ->check(CLI::IsMember({"sensor", "timer", "frame"}))
      ->capture_default_str();
  app.add_option("--timeout-periods", opt.timeout_periods,
                 with_range("realtime, sensor sync: periods after the last SENSOR before a "
                            "no-new-data cycle",
                            lim::kTimeoutPeriods))
      ->capture_default_str();
  app.add_option("--sync-timeout", opt.sync_timeout_s,
                 with_range("sync frame: wall-clock seconds without SYNC before the safe state",
                            lim::kSyncTimeout))
      ->capture_default_str();
  app.add_option("--rate", opt.rate_hz, with_range("realtime: control rate", lim::kRate))
      ->capture_default_str();
  app.add_option("--duration", opt.duration_s,
                 with_range("realtime: stop after this long (0: never)", lim::kDuration));
  app.add_option("--idle-timeout", opt.idle_timeout_s,
                 with_range("exit when the bus is silent this long", lim::kIdleTimeout))
      ->capture_default_str();
  app.add_option("--stats", opt.stats_path,
                 "write counters as JSON to this file (as PATH.partial, renamed at exit)");
  app.add_option("--status-every", opt.status_every,
                 with_range("cycles between STATUS frames (0: none)", lim::kStatusEvery))
      ->capture_default_str();
  app.add_option("--params", opt.params, "the compiled-in parameter set (--list-params lists them)")
      ->capture_default_str();
  app.add_flag("--list-params", opt.list_params,
               "print the parameter sets (name, n, r, rate, delay, spec) and exit, after checking "
               "--params and --spec when given");
  app.add_option("--spec", opt.spec_path,
                 "the design spec the plant runs: the parameter set must have been synthesised "
                 "for it (spec name, n, r, rate, delay), else exit 2");
  app.add_option("--sensor-set", opt.sensor_set,
                 "the SENSOR layout the bus carries (default: the parameter set's); a set that "
                 "needs a signal it lacks refuses to start (FAULT 0x6330)");
  launch.add_to(app);
  ck.parse(app, argc, argv);
  const fw::ParamSet* set = fw::find_param_set(opt.params);
  if (set == nullptr) {
    ck.usage("--params '" + opt.params +
             "': unknown parameter set; known: " + fw::param_set_names());
  }
  if (!opt.spec_path.empty()) {
    imptrack::design::Spec spec;
    std::string why;
    if (!fw::load_spec(opt.spec_path, spec, why)) ck.usage(why);
    why = fw::spec_mismatch(*set, spec);
    if (!why.empty()) ck.usage("--spec: " + why);
  }
  opt.bus_layout = set->layout;
  if (!opt.sensor_set.empty()) {
    std::string why;
    opt.bus_layout = imptrack::sil::choose_sensor_set(opt.sensor_set, *set->layout, why);
    if (opt.bus_layout == nullptr) ck.usage("--sensor-set " + why);
  }
  // After the checks of --params and --spec: `--params X --spec F --list-params` checks them.
  if (opt.list_params) {
    std::fputs(fw::param_set_table().c_str(), stdout);
    return std::fflush(stdout) == 0 && !std::ferror(stdout) ? 0 : 1;
  }
  if (opt.realtime && app.count("--rate") == 0) opt.rate_hz = set->rate_hz;
  validate(opt, app, ck);
  launch.check(ck);
  // The stats file is created now: an unwritable path is bad input, found before the bus.
  imptrack::sil::OutputFile stats;
  std::string err;
  if (!opt.stats_path.empty() && !stats.open(opt.stats_path, err)) ck.usage("--stats: " + err);
  imptrack::sil::install_stop_handlers();
  const imptrack::sil::RealtimeReport realtime = launch.apply_realtime("imptrack-fw-sil");

  return fw::with_params(opt.params, opt.arith, [&](const auto& params, const auto& scaling) {
    return run(opt, params, scaling, stats, launch, realtime);
  });
}
