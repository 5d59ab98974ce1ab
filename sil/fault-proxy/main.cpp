// imptrack-fault-proxy: a CAN gateway between the plant's bus (side A, e.g. vcan0) and the
// firmware's bus (side B, e.g. vcan1) that forwards every frame in both directions and injects
// configurable, seeded, deterministic faults. Used by the fault campaign (tests/fault/).
//
//   a2b: plant -> firmware (REFERENCE 0x071, SENSOR 0x101, SYNC 0x070)
//   b2a: firmware -> plant (COMMAND 0x180, STATUS 0x6F0)
//
// What is done to each frame is the Engine's (rules.hpp: the time base, the generator, the
// rules, the counts); this file is the wiring: options (options.hpp), the two SocketCAN ports,
// the poll loop that feeds the Engine received frames and the clock, and the --json file. Stop
// signals, the launch options, port opening and the idle timeout are the SIL runtime's
// (imptrack/sil/runtime.hpp), as in every SIL program.
//
// Faults (all but bursts act only inside the window [--from, --until) of plant time):
//   --drop DIR:ID:P        drop each frame with probability P (repeatable)
//   --burst DIR:ID:T:N     drop N consecutive frames of ID from plant time T on (repeatable)
//   --jitter-us J          delay each frame by U(0, J) us; per-ID order is kept (a frame is never
//                          released before an earlier frame of the same ID and direction);
//                          frames of different IDs may overtake each other
//   --pace-order           bus-paced runs: SYNC (a2b) and STATUS (b2a), the frames that close a
//                          cycle, are never released before an earlier frame of their
//                          direction, so jitter and duplicates stay within the cycle
//   --duplicate DIR:ID:P   send a second copy with probability P, --duplicate-delay-us later
//   --bitflip DIR:ID:P     flip one uniformly chosen bit of the 8 data bytes with probability P;
//                          each corrupted frame is counted (only when its send succeeded)
//   --stuck-sensor         SENSOR frames carry the values of the first SENSOR of the window,
//                          re-encoded with the frame's own (advancing) alive counter and a valid
//                          CRC: a faulty sensor, not a bus fault
//   --range-sensor POS_M   SENSOR position replaced by POS_M (valid CRC, own counter)
//   --flood-factor F       inject foreign-ID frames at F x the wall-clock frame rate
//                          (--rate / --time-scale) on --flood-side (a|b|both), or with
//                          --flood-plant-time F frames per SENSOR frame (plant time);
//                          IDs exclude the protocol's, random DLC and data
// DIR is a2b, b2a or both; ID is hex (0x101) or '*' (every ID except SYNC 0x070: in bus-paced
// runs SYNC stands in for the firmware's own cycle timer, which a bus fault cannot take away;
// name 0x070 explicitly to fault it).
//
// Output (--json): configuration, per direction forwarded/dropped/delayed/duplicated/corrupted
// counts (also per ID), flood counts, send failures, kernel drops, and the events with their
// kernel receive timestamps (CLOCK_REALTIME ns, the clock of candump) and plant steps: the first
// and last frame of every burst, the first and last frame affected in the window.
// Exits on SIGTERM/SIGINT, or after --idle-timeout seconds without any frame.
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "imptrack/hal/clock.hpp"
#include "imptrack/hal/socketcan.hpp"
#include "imptrack/sil/cli.hpp"
#include "imptrack/sil/runtime.hpp"
#include "options.hpp"
#include "rules.hpp"

namespace {

namespace hal = imptrack::hal;
namespace fp = imptrack::fault_proxy;
namespace sil = imptrack::sil;

constexpr const char* kProg = "imptrack-fault-proxy";

}  // namespace

int main(int argc, char** argv) {
  fp::Options opt = fp::parse_options(argc, argv);
  // The JSON file is created now: an unwritable path is bad input, found before the buses.
  sil::OutputFile json_out;
  std::string err;
  if (!opt.json_path.empty() && !json_out.open(opt.json_path, err))
    fp::kCheck.usage("--json: " + err);

  sil::install_stop_handlers();
  const sil::RealtimeReport realtime = opt.launch.apply_realtime(kProg);

  hal::SocketCanPort port[2];
  const std::string names[2] = {opt.bus_a, opt.bus_b};
  for (int d = 0; d < 2; ++d) {
    hal::CanConfig cfg = sil::can_config(names[d].c_str());
    cfg.error_mask = 0;  // error frames are not forwarded
    if (!sil::open_can_port(port[d], cfg, kProg)) return sil::kExitBus;
  }
  opt.launch.signal_ready(kProg);  // both ports open: forwarding starts now

  fp::Engine engine(opt.rules);
  std::vector<fp::Transmit> out;
  auto send_all = [&] {
    for (const fp::Transmit& t : out) engine.sent(t, port[t.port].send(t.frame).ok());
    out.clear();
  };
  sil::IdleTimeout idle(opt.idle_timeout_s);

  pollfd fds[2] = {{port[0].fd(), POLLIN, 0}, {port[1].fd(), POLLIN, 0}};
  while (!sil::stop_requested()) {
    std::int64_t now = hal::monotonic_ns();
    engine.on_clock(now, out);  // delayed frames due, the wall-clock flood
    send_all();
    std::int64_t wake = now + 100'000'000;  // 100 ms, to see signals and the idle timeout
    if (const auto due = engine.next_due_ns()) wake = std::min(wake, *due);
    const std::int64_t wait_ns = std::max<std::int64_t>(0, wake - now);
    const timespec ts{static_cast<time_t>(wait_ns / 1'000'000'000),
                      static_cast<long>(wait_ns % 1'000'000'000)};
    const int n = ppoll(fds, 2, &ts, nullptr);
    if (n < 0 && errno != EINTR) {
      std::perror("imptrack-fault-proxy: ppoll");
      break;
    }
    bool any = false;
    for (int d = 0; d < 2; ++d) {
      for (;;) {  // drain this side
        hal::CanFrame f;
        hal::RxInfo info;
        const hal::Status s = port[d].receive(f, info, 0);
        if (s.code == hal::Errc::kTimeout || !s.ok()) break;
        if (f.error) continue;
        any = true;
        engine.on_frame(d, f, info.timestamp_ns, hal::monotonic_ns(), out);
        send_all();
      }
    }
    now = hal::monotonic_ns();
    if (any) idle.touch(now);
    if (idle.expired(now)) break;
  }
  engine.flush(out);  // what is still delayed
  send_all();

  nlohmann::json j = engine.results_json();
  j["config"] = fp::config_json(opt, engine);
  j["kernel_drops"] = {{"a", port[0].stats().rx_kernel_drops},
                       {"b", port[1].stats().rx_kernel_drops}};
  j["realtime"] = sil::to_json(realtime);
  int rc = sil::kExitOk;
  if (json_out.is_open() && !sil::write_and_commit(json_out, j.dump(2) + "\n", err)) {
    std::fprintf(stderr, "imptrack-fault-proxy: --json: %s\n", err.c_str());
    rc = sil::kExitRunFailed;
  }
  const fp::Counts& a = engine.total(fp::kA2B);
  const fp::Counts& b = engine.total(fp::kB2A);
  std::fprintf(stderr,
               "imptrack-fault-proxy: steps %ld; a2b fwd %llu drop %llu+%llu corrupt %llu; b2a fwd "
               "%llu drop %llu+%llu corrupt %llu; flood %llu/%llu\n",
               engine.steps_seen(), (unsigned long long)a.forwarded,
               (unsigned long long)a.dropped_random, (unsigned long long)a.dropped_burst,
               (unsigned long long)a.corrupted, (unsigned long long)b.forwarded,
               (unsigned long long)b.dropped_random, (unsigned long long)b.dropped_burst,
               (unsigned long long)b.corrupted, (unsigned long long)engine.flood_sent(0),
               (unsigned long long)engine.flood_sent(1));
  return rc;
}
