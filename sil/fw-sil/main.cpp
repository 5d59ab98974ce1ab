// imptrack-fw-sil: the firmware application on the SocketCAN HAL backend, for SIL.
//
// The control cycle is firmware/include/imptrack/app/axis.hpp, the parameters come from the
// design tool's generated header (imptrack/params/hydraulic_1khz.hpp), and the bus is a real
// kernel CAN interface. Modes:
//   lockstep  (default) event-driven: every SENSOR frame is answered by one COMMAND at once;
//             the plant advances only when the command has arrived.
//   realtime  a cycle per period on the wall clock, in one of two synchronisations (--sync):
//     sensor  (default) the cycle is triggered by the SENSOR frame's arrival, as a servo drive
//             synchronises to its sensor/SYNC message, with a watchdog: when no SENSOR arrived
//             --timeout-periods (1.5) periods after the last one, a NO_NEW_DATA cycle runs, and
//             then one per period while the data stays away. Two clocks never beat against each
//             other, and a lost sensor is still seen within N+0.5 periods.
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
#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "imptrack/app/axis.hpp"
#include "imptrack/hal/clock.hpp"
#include "imptrack/hal/socketcan.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"
#include "imptrack/sil/cli.hpp"
#include "imptrack/sil/runtime.hpp"

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

namespace hp = imptrack::params::hydraulic_1khz;
namespace hal = imptrack::hal;

struct Options {
  std::string bus = "vcan0";
  std::string arith = "double";
  bool realtime = false;
  std::string sync = "sensor";
  double timeout_periods = 1.5;
  double sync_timeout_s = 0.5;
  double rate_hz = hp::kRateHz;
  double idle_timeout_s = 30.0;
  double duration_s = 0.0;  // realtime: stop after this long (0: until signalled)
  std::string stats_path;
  int status_every = 100;  // cycles per STATUS heartbeat (10 Hz at 1 kHz)
};

bool send_payload(hal::SocketCanPort& port, std::uint32_t id, const imptrack::protocol::Payload& p,
                  std::uint64_t& send_errors) {
  hal::CanFrame f;
  f.id = id;
  f.len = imptrack::protocol::kFrameLen;
  std::memcpy(f.data.data(), p, imptrack::protocol::kFrameLen);
  const hal::Status s = port.send(f);
  if (!s.ok()) {
    ++send_errors;
    return false;
  }
  return true;
}

template <typename Value, typename Coef>
int run(const Options& opt, const imptrack::ControllerParams<Value, Coef, 3, 2>& params,
        const imptrack::Scaling<3, 2>& scaling, imptrack::sil::OutputFile& stats,
        imptrack::sil::LaunchOptions& launch, const imptrack::sil::RealtimeReport& realtime) {
  using AxisT = imptrack::app::Axis<Value, Coef>;
  typename AxisT::Ctrl ctrl;
  if (const auto st = AxisT::Ctrl::create(params, ctrl); st != imptrack::ParamCheck::kOk) {
    std::fprintf(stderr, "imptrack-fw-sil: parameters rejected: %s\n", imptrack::to_string(st));
    return imptrack::sil::kExitRunFailed;  // the build's own parameters: not the user's input
  }
  AxisT axis(ctrl, AxisT::make_gains(scaling), scaling);

  hal::SocketCanPort port;
  hal::CanConfig cfg;
  cfg.interface = opt.bus.c_str();
  cfg.rcvbuf_bytes = 1 << 20;
  if (const hal::Status s = port.open(cfg); !s.ok()) {
    std::fprintf(stderr, "imptrack-fw-sil: cannot open %s: %s (%s, errno %d %s)\n",
                 opt.bus.c_str(), hal::to_string(s.code), s.op, s.sys_errno,
                 std::strerror(s.sys_errno));
    return imptrack::sil::kExitBus;
  }

  std::uint64_t send_errors = 0, rx_errors = 0, cycles = 0, cycles_without_sensor = 0;
  std::uint64_t error_frames = 0, overruns = 0, sync_errors = 0, sync_losses = 0;
  imptrack::protocol::Payload out{};
  const std::int64_t period_ns = static_cast<std::int64_t>(1e9 / opt.rate_hz + 0.5);
  std::int64_t last_rx_ns = hal::monotonic_ns();
  const std::int64_t idle_ns = static_cast<std::int64_t>(opt.idle_timeout_s * 1e9);

  auto handle = [&](const hal::CanFrame& f) {
    if (f.error) {
      ++error_frames;
      return false;
    }
    return axis.on_frame(f.id, f.data.data(), f.len, out);
  };
  {
    // Boot-up announcement: the plant starts its cycle only after seeing this frame.
    imptrack::protocol::Payload st{};
    axis.make_status(st);
    send_payload(port, imptrack::protocol::StatusMsg::kId, st, send_errors);
  }
  launch.signal_ready("imptrack-fw-sil");  // port open, boot-up sent: the loop starts now
  auto heartbeat = [&] {
    if (opt.status_every > 0 && cycles % static_cast<std::uint64_t>(opt.status_every) == 0) {
      imptrack::protocol::Payload st{};
      axis.make_status(st);
      send_payload(port, imptrack::protocol::StatusMsg::kId, st, send_errors);
    }
  };

  // One wait for the next cycle trigger (the frame `trigger_id`) until deadline_ns, waking at
  // least every 100 ms to see signals. Other frames go to the axis; error frames and receive
  // errors are counted.
  enum class Wake { kTrigger, kTimeout, kOther, kStop };
  auto wait_trigger = [&](std::int64_t deadline_ns, std::uint32_t trigger_id, hal::CanFrame& f,
                          hal::RxInfo& info) {
    const std::int64_t wait = std::min<std::int64_t>(
        std::max<std::int64_t>(deadline_ns - hal::monotonic_ns(), 0), 100'000'000);
    const hal::Status s = port.receive(f, info, wait);
    if (s.code == hal::Errc::kTimeout) {
      return hal::monotonic_ns() < deadline_ns ? Wake::kOther : Wake::kTimeout;
    }
    if (!s.ok()) {
      ++rx_errors;
      const bool gone = s.code == hal::Errc::kInterfaceDown || s.code == hal::Errc::kNotOpen;
      return gone ? Wake::kStop : Wake::kOther;
    }
    last_rx_ns = hal::monotonic_ns();
    if (f.error) {
      ++error_frames;
      return Wake::kOther;
    }
    if (f.id != trigger_id) {
      axis.receive(f.id, f.data.data(), f.len);
      return Wake::kOther;
    }
    return Wake::kTrigger;
  };

  if (opt.sync == "frame") {
    // Bus-paced (see the header comment): SYNC triggers the cycle; REFERENCE and SENSOR frames
    // received before it count in it.
    const std::int64_t sync_timeout_ns = static_cast<std::int64_t>(opt.sync_timeout_s * 1e9);
    std::int64_t watchdog = hal::monotonic_ns() + sync_timeout_ns;
    bool lost = false, seen_sync = false;
    imptrack::protocol::Payload st{};
    while (!g_stop.load()) {
      if (hal::monotonic_ns() - last_rx_ns > idle_ns) break;
      hal::CanFrame f;
      hal::RxInfo info;
      const Wake w = wait_trigger(watchdog, imptrack::protocol::SyncMsg::kId, f, info);
      if (w == Wake::kStop) break;
      if (w == Wake::kOther) continue;
      if (w == Wake::kTimeout) {
        // No SYNC for --sync-timeout: the time master is gone. Safe state, then a 10 Hz
        // heartbeat so a master that comes back sees this node.
        if (!lost && seen_sync) ++sync_losses;  // a master that never started is no loss
        lost = true;
        axis.time_base_lost();
        axis.make_status(st);
        send_payload(port, imptrack::protocol::StatusMsg::kId, st, send_errors);
        watchdog = hal::monotonic_ns() + 100'000'000;
        continue;
      }
      imptrack::protocol::SyncMsg y;
      if (imptrack::protocol::decode(f.data.data(), f.len, y) != imptrack::protocol::DecodeError::kOk) {
        ++sync_errors;  // counted and dropped: no cycle on a corrupted trigger
        continue;
      }
      lost = false;
      seen_sync = true;
      watchdog = last_rx_ns + sync_timeout_ns;
      ++cycles;
      if (axis.cycle_on_sync(y.counter, out)) {
        send_payload(port, imptrack::protocol::CommandMsg::kId, out, send_errors);
      } else {
        ++cycles_without_sensor;
      }
      axis.make_status(st);  // closes the cycle: the master's pace
      send_payload(port, imptrack::protocol::StatusMsg::kId, st, send_errors);
    }
  } else if (!opt.realtime) {
    while (!g_stop.load()) {
      hal::CanFrame f;
      hal::RxInfo info;
      const hal::Status s = port.receive(f, info, 100'000'000);  // 100 ms, to see signals
      if (s.code == hal::Errc::kTimeout) {
        if (hal::monotonic_ns() - last_rx_ns > idle_ns) break;
        // Idle: keep announcing ourselves so a plant that starts later sees us (10 Hz).
        imptrack::protocol::Payload st{};
        axis.make_status(st);
        send_payload(port, imptrack::protocol::StatusMsg::kId, st, send_errors);
        continue;
      }
      if (!s.ok()) {
        ++rx_errors;
        if (s.code == hal::Errc::kInterfaceDown || s.code == hal::Errc::kNotOpen) break;
        continue;
      }
      last_rx_ns = hal::monotonic_ns();
      if (handle(f)) {
        send_payload(port, imptrack::protocol::CommandMsg::kId, out, send_errors);
        ++cycles;
        heartbeat();
      }
    }
  } else if (opt.sync == "sensor") {
    // Sensor-synchronised cycle with a watchdog (see the header comment).
    const std::int64_t watchdog_ns = static_cast<std::int64_t>(opt.timeout_periods * period_ns);
    const std::int64_t end_ns =
        opt.duration_s > 0 ? hal::monotonic_ns() + static_cast<std::int64_t>(opt.duration_s * 1e9)
                           : INT64_MAX;
    std::int64_t deadline = hal::monotonic_ns() + watchdog_ns;
    while (!g_stop.load() && hal::monotonic_ns() < end_ns) {
      if (hal::monotonic_ns() - last_rx_ns > idle_ns) break;
      hal::CanFrame f;
      hal::RxInfo info;
      const Wake w = wait_trigger(deadline, imptrack::protocol::SensorMsg::kId, f, info);
      if (w == Wake::kStop) break;
      if (w == Wake::kOther) continue;
      if (w == Wake::kTimeout) {
        // No SENSOR within the watchdog time: a cycle on no new data, then one per period.
        ++cycles;
        ++cycles_without_sensor;
        axis.set_overruns(static_cast<std::uint32_t>(overruns));
        if (axis.cycle(out)) send_payload(port, imptrack::protocol::CommandMsg::kId, out, send_errors);
        heartbeat();
        deadline += period_ns;
        continue;
      }
      // A cycle starting more than a period after its sample arrived has overrun its slot.
      if (info.has_timestamp && hal::realtime_ns() - info.timestamp_ns > period_ns) ++overruns;
      ++cycles;
      axis.set_overruns(static_cast<std::uint32_t>(overruns));
      if (axis.on_frame(f.id, f.data.data(), f.len, out)) {
        send_payload(port, imptrack::protocol::CommandMsg::kId, out, send_errors);
      } else {
        ++cycles_without_sensor;  // a SENSOR that gave no usable sample (CRC, repeated, ...)
      }
      heartbeat();
      deadline = last_rx_ns + watchdog_ns;
    }
  } else {
    hal::PeriodicTimer timer;
    if (const hal::Status s = timer.start(period_ns); !s.ok()) {
      std::fprintf(stderr, "imptrack-fw-sil: timer: %s\n", hal::to_string(s.code));
      return imptrack::sil::kExitRunFailed;
    }
    const std::int64_t end_ns =
        opt.duration_s > 0 ? hal::monotonic_ns() + static_cast<std::int64_t>(opt.duration_s * 1e9)
                           : INT64_MAX;
    while (!g_stop.load() && hal::monotonic_ns() < end_ns) {
      (void)timer.wait();
      for (;;) {  // drain: the newest SENSOR and REFERENCE of this period count
        hal::CanFrame f;
        hal::RxInfo info;
        const hal::Status s = port.receive(f, info, 0);
        if (s.code == hal::Errc::kTimeout) break;
        if (!s.ok()) {
          ++rx_errors;
          break;
        }
        last_rx_ns = hal::monotonic_ns();
        if (f.error) {
          ++error_frames;
          continue;
        }
        axis.receive(f.id, f.data.data(), f.len);
      }
      ++cycles;
      axis.set_overruns(static_cast<std::uint32_t>(timer.overruns()));
      if (axis.cycle(out)) {
        send_payload(port, imptrack::protocol::CommandMsg::kId, out, send_errors);
      } else {
        ++cycles_without_sensor;
      }
      heartbeat();
      if (hal::monotonic_ns() - last_rx_ns > idle_ns) break;
    }
    overruns = timer.overruns();
  }

  const auto& c = axis.counters();
  nlohmann::json j = {{"arith", opt.arith},
                      {"mode", opt.sync == "frame" ? "sync-frame" : opt.realtime ? "realtime" : "lockstep"},
                      {"sync", opt.realtime || opt.sync == "frame" ? opt.sync : "sensor"},
                      {"sync_errors", sync_errors},
                      {"sync_losses", sync_losses},
                      {"cycles", cycles},
                      {"cycles_without_sensor", cycles_without_sensor},
                      {"sensor_ok", c.sensor_ok},
                      {"reference_ok", c.reference_ok},
                      {"commands", c.commands},
                      {"crc_errors", c.crc_errors},
                      {"wrong_length", c.wrong_length},
                      {"foreign_ids", c.foreign_ids},
                      {"reference_stale", c.reference_stale},
                      {"sensor_lost", c.sensor_lost},
                      {"sensor_repeated", c.sensor_repeated},
                      {"no_new_data", c.no_new_data},
                      {"implausible", c.implausible},
                      {"safe_state_entries", c.safe_state_entries},
                      {"recoveries", c.recoveries},
                      {"final_state", static_cast<int>(axis.state())},
                      {"fault_code", static_cast<int>(axis.fault())},
                      {"overruns", overruns},
                      {"saturated_steps", c.saturated},
                      {"send_errors", send_errors},
                      {"rx_errors", rx_errors},
                      {"error_frames", error_frames},
                      {"kernel_drops", port.stats().rx_kernel_drops},
                      {"tx_retries", port.stats().tx_retries},
                      {"realtime", imptrack::sil::to_json(realtime)}};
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
    if (app.count(opt) > 0 && !allowed) ck.usage(std::string(opt) + " applies to " + mode + " only");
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
  launch.add_to(app);
  ck.parse(app, argc, argv);
  validate(opt, app, ck);
  launch.check(ck);
  // The stats file is created now: an unwritable path is bad input, found before the bus.
  imptrack::sil::OutputFile stats;
  std::string err;
  if (!opt.stats_path.empty() && !stats.open(opt.stats_path, err)) ck.usage("--stats: " + err);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  const imptrack::sil::RealtimeReport realtime = launch.apply_realtime("imptrack-fw-sil");

  const auto identity = imptrack::Scaling<3, 2>::identity();
  if (opt.arith == "double") return run(opt, hp::kDouble, identity, stats, launch, realtime);
  if (opt.arith == "float") return run(opt, hp::kFloat, identity, stats, launch, realtime);
  return run(opt, hp::kFixed, hp::kFixedScaling, stats, launch, realtime);
}
