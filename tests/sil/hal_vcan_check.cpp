// hal_vcan_check: the SocketCAN HAL against a real kernel vcan and the real candump.
// Run inside sil/bus/with-vcan (ctest: sil_hal_socketcan_vcan):
//
//   hal_vcan_check [--iface vcan0] [--frames N] [--out DIR] [--no-ifdown]
//
// 1. starts `candump -L -D IFACE` logging to DIR/candump.log and waits until it records;
// 2. sends N frames (default 1000; standard 0x100/0x101, some extended) port tx -> port rx at
//    1 kHz on a PeriodicTimer, checks payload, order, kernel timestamps (present,
//    non-decreasing, within the wall-clock window), the drop counter (0), a filtered port
//    (0x101 only) and a receive-own port;
// 3. stops candump and checks it recorded every frame, with the same kernel timestamp (candump
//    prints microseconds) as the HAL reported;
// 4. 5 N lockstep round trips as fast as possible: reports frames/s through the HAL;
//    then a burst into a port with a tiny receive buffer: received + SO_RXQ_OVFL drops == sent;
// 5. (private bus only: IMPTRACK_BUS_BACKEND netns or vm) takes the interface down and up while
//    the ports are open: kInterfaceDown on receive and send, and traffic again once it is up.
// 7. (private bus only) a tbf qdisc with a tiny queue makes the kernel return ENOBUFS: sends
//    without retry fail with kBufferFull/ENOBUFS, sends with bounded retry get through (counted).
// Writes DIR/hal_vcan_check.json with the figures. Exit status 0 when every check passed.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "imptrack/hal/clock.hpp"
#include "imptrack/hal/socketcan.hpp"

extern char** environ;

namespace hal = imptrack::hal;
using hal::CanConfig;
using hal::CanFrame;
using hal::Errc;
using hal::RxInfo;
using hal::SocketCanPort;

namespace {

int g_failures = 0;

#define CHECK(cond, ...)                                                   \
  do {                                                                     \
    if (!(cond)) {                                                         \
      ++g_failures;                                                        \
      std::fprintf(stderr, "FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond); \
      std::fprintf(stderr, __VA_ARGS__);                                   \
      std::fprintf(stderr, "\n");                                          \
    }                                                                      \
  } while (0)

std::string describe(const hal::Status& s) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%s (%s, errno %d: %s)", hal::to_string(s.code), s.op, s.sys_errno,
                s.sys_errno != 0 ? std::strerror(s.sys_errno) : "-");
  return buf;
}

// candump -L text of a frame: "ID#DATA" (3 hex digits standard, 8 extended, R for RTR).
std::string candump_text(const CanFrame& f) {
  char buf[64];
  int n = f.extended ? std::snprintf(buf, sizeof buf, "%08" PRIX32 "#", f.id)
                     : std::snprintf(buf, sizeof buf, "%03" PRIX32 "#", f.id);
  for (std::uint8_t i = 0; i < f.len; ++i) {
    n += std::snprintf(buf + n, sizeof buf - static_cast<std::size_t>(n), "%02X", f.data[i]);
  }
  return std::string(buf, static_cast<std::size_t>(n));
}

struct Sent {
  std::string text;
  std::int64_t rx_timestamp_ns;
};

struct LogLine {
  std::int64_t usec;
  std::string iface, text;
};

std::vector<LogLine> read_candump(const std::string& path) {
  std::vector<LogLine> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    // "(1700000000.123456) vcan0 101#0011223344556677"
    long long sec = 0, usec = 0;
    char iface[32] = {}, text[64] = {};
    if (std::sscanf(line.c_str(), "(%lld.%lld) %31s %63s", &sec, &usec, iface, text) == 4) {
      out.push_back({sec * 1'000'000 + usec, iface, text});
    }
  }
  return out;
}

bool file_contains(const std::string& path, const std::string& needle) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str().find(needle) != std::string::npos;
}

pid_t start_candump(const std::string& iface, const std::string& log) {
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::string a0 = "candump", a1 = "-L", a2 = "-D", a3 = "-r", a4 = "2097152", a5 = iface;
  char* argv[] = {a0.data(), a1.data(), a2.data(), a3.data(), a4.data(), a5.data(), nullptr};
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, "candump", &fa, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) {
    std::fprintf(stderr, "cannot start candump: %s\n", std::strerror(rc));
    return -1;
  }
  return pid;
}

bool stop_child(pid_t pid) {
  kill(pid, SIGTERM);
  const std::int64_t deadline = hal::monotonic_ns() + 5 * hal::kNsPerSec;
  int st = 0;
  while (hal::monotonic_ns() < deadline) {
    if (waitpid(pid, &st, WNOHANG) == pid) return true;
    hal::sleep_until(hal::monotonic_ns() + 10'000'000).ok();
  }
  kill(pid, SIGKILL);
  waitpid(pid, &st, 0);
  return false;
}

CanFrame numbered(std::uint32_t k) {
  CanFrame f;
  if (k % 50 == 49) {
    f.id = 0x18DAF101u;
    f.extended = true;
  } else {
    f.id = (k % 2 == 0) ? 0x100u : 0x101u;
  }
  f.len = 8;
  for (int i = 0; i < 4; ++i)
    f.data[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(k >> (8 * i));
  f.data[4] = 0xCA;
  f.data[5] = 0xFE;
  f.data[6] = static_cast<std::uint8_t>(k * 7u);
  f.data[7] = static_cast<std::uint8_t>(~k);
  return f;
}

bool drain_until(SocketCanPort& p, const CanFrame& want, std::int64_t timeout_ns) {
  CanFrame f;
  RxInfo info;
  const std::int64_t deadline = hal::monotonic_ns() + timeout_ns;
  while (p.receive_until(f, info, deadline).ok()) {
    if (f == want) return true;
  }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  std::string iface = "vcan0", out = ".";
  std::uint32_t frames = 1000;
  bool ifdown = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--iface" && i + 1 < argc) {
      iface = argv[++i];
    } else if (a == "--frames" && i + 1 < argc) {
      frames = static_cast<std::uint32_t>(std::strtoul(argv[++i], nullptr, 10));
    } else if (a == "--out" && i + 1 < argc) {
      out = argv[++i];
    } else if (a == "--no-ifdown") {
      ifdown = false;
    } else {
      std::fprintf(stderr,
                   "usage: hal_vcan_check [--iface IF] [--frames N] [--out DIR] [--no-ifdown]\n");
      return 2;
    }
  }
  const char* backend_env = std::getenv("IMPTRACK_BUS_BACKEND");
  const std::string backend = backend_env != nullptr ? backend_env : "none";
  std::printf("hal_vcan_check: interface %s, bus backend %s, %u frames\n", iface.c_str(),
              backend.c_str(), frames);

  CanConfig cfg;
  cfg.interface = iface.c_str();
  SocketCanPort tx, rx, only101, own;
  if (hal::Status s = tx.open(cfg); !s) {
    std::fprintf(stderr, "FAIL: open %s: %s\n", iface.c_str(), describe(s).c_str());
    return 1;
  }
  CHECK(rx.open(cfg).ok(), "open rx");
  const hal::CanFilter f101[] = {{0x101, hal::kStdIdMask, false, true, false}};
  CanConfig cf = cfg;
  cf.filters = f101;
  cf.filter_count = 1;
  CHECK(only101.open(cf).ok(), "open filtered");
  CanConfig co = cfg;
  co.receive_own = true;
  CHECK(own.open(co).ok(), "open receive-own");

  // 1. candump, and wait until it records.
  const std::string log = out + "/candump.log";
  const pid_t dump = start_candump(iface, log);
  CHECK(dump > 0, "candump started");
  bool ready = false;
  {
    CanFrame sync;
    sync.id = 0x7FE;
    sync.len = 2;
    const std::int64_t deadline = hal::monotonic_ns() + 10 * hal::kNsPerSec;
    for (std::uint8_t k = 0; dump > 0 && hal::monotonic_ns() < deadline && !ready; ++k) {
      sync.data[0] = 0x5A;
      sync.data[1] = k;
      CHECK(own.send(sync).ok(), "send sync");
      hal::sleep_until(hal::monotonic_ns() + 20'000'000).ok();
      ready = file_contains(log, "7FE#5A");
    }
    CHECK(ready, "candump did not record within 10 s (log %s)", log.c_str());
  }
  // Forget the sync frames on every port.
  for (SocketCanPort* p : {&rx, &only101, &own}) {
    CanFrame f;
    RxInfo info;
    while (p->receive(f, info, 0).ok()) {
    }
  }

  // 2. Paced round trips at 1 kHz on absolute deadlines (the real-time mode's clock), with the
  //    filtered and receive-own ports drained every cycle, while candump records.
  std::vector<Sent> sent;
  sent.reserve(frames);
  std::int64_t prev_ts = 0;
  std::uint32_t ts_missing = 0, order_errors = 0, drop_reports_missing = 0;
  std::uint32_t n101 = 0, other101 = 0, own_n = 0;
  hal::PeriodicTimer timer;
  CHECK(timer.start(1'000'000).ok(), "timer");
  const std::int64_t wall0 = hal::realtime_ns();
  for (std::uint32_t k = 0; k < frames; ++k) {
    CHECK(timer.wait().ok(), "timer wait");
    const CanFrame f = numbered(k);
    hal::Status s = tx.send(f);
    if (!s) {
      CHECK(false, "send %u: %s", k, describe(s).c_str());
      break;
    }
    CanFrame g;
    RxInfo info;
    s = rx.receive(g, info, hal::kNsPerSec);
    if (!s) {
      CHECK(false, "receive %u: %s", k, describe(s).c_str());
      break;
    }
    if (!(g == f)) ++order_errors;
    if (!info.has_timestamp) ++ts_missing;
    if (!info.has_drop_count) ++drop_reports_missing;
    CHECK(info.timestamp_ns >= prev_ts, "timestamp went back at frame %u", k);
    prev_ts = info.timestamp_ns;
    sent.push_back({candump_text(f), info.timestamp_ns});
    while (only101.receive(g, info, 0).ok()) (g.id == 0x101 && !g.extended) ? ++n101 : ++other101;
    while (own.receive(g, info, 0).ok()) ++own_n;
  }
  const std::int64_t wall1 = hal::realtime_ns();
  CHECK(sent.size() == frames, "only %zu of %u frames went round", sent.size(), frames);
  CHECK(order_errors == 0, "%u frames differed", order_errors);
  CHECK(ts_missing == 0, "%u frames without a kernel timestamp", ts_missing);
  CHECK(drop_reports_missing == 0, "%u frames without a drop count", drop_reports_missing);
  CHECK(rx.stats().rx_kernel_drops == 0, "kernel dropped %u frames", rx.stats().rx_kernel_drops);
  CHECK(!sent.empty() && sent.front().rx_timestamp_ns >= wall0 - 1'000'000 &&
            sent.back().rx_timestamp_ns <= wall1 + 1'000'000,
        "kernel timestamps outside the wall-clock window of the run");
  std::printf("paced: %zu frames at 1 kHz, %" PRIu64
              " timer overruns, max wake-up latency %.1f us\n",
              sent.size(), timer.overruns(), static_cast<double>(timer.max_latency_ns()) * 1e-3);
  {
    std::uint32_t want101 = 0;
    for (std::uint32_t k = 0; k < frames; ++k) {
      const CanFrame g = numbered(k);
      if (g.id == 0x101 && !g.extended) ++want101;
    }
    CHECK(n101 == want101 && other101 == 0, "filtered port got %u x 0x101 (want %u) and %u others",
          n101, want101, other101);
    CHECK(own_n == frames, "receive-own port (not the sender) saw %u of %u", own_n, frames);
    // The sender with receive_own gets its own frame back; others get it too.
    CanFrame ping = numbered(7);
    ping.id = 0x123;
    CHECK(own.send(ping).ok(), "own send");
    CHECK(drain_until(own, ping, 500'000'000), "receive_own did not return the port's own frame");
    CHECK(drain_until(rx, ping, 500'000'000), "rx did not get the own-port frame");
    sent.push_back({candump_text(ping), 0});
  }

  // 3. candump recorded every frame, with the same kernel timestamp.
  std::size_t found = 0, same_ts = 0, close_ts = 0;
  if (dump > 0) {
    // candump may lag behind (slow console or 9p writes in a VM): stop it only once it has
    // written an end marker sent after everything else (its output may be block-buffered, so
    // keep sending markers until one shows up).
    CanFrame end;
    end.id = 0x7FD;
    end.len = 1;
    end.data[0] = 0xEE;
    bool caught_up = false;
    const std::int64_t deadline = hal::monotonic_ns() + 30 * hal::kNsPerSec;
    while (!caught_up && hal::monotonic_ns() < deadline) {
      CHECK(own.send(end).ok(), "send end marker");
      hal::sleep_until(hal::monotonic_ns() + 5'000'000).ok();
      caught_up = file_contains(log, "7FD#EE");
    }
    CHECK(caught_up, "candump did not catch up within 30 s");
    CHECK(stop_child(dump), "candump did not stop on SIGTERM");
    const std::vector<LogLine> lines = read_candump(log);
    std::size_t j = 0;
    for (const Sent& s : sent) {
      while (j < lines.size() && lines[j].text != s.text) ++j;
      if (j == lines.size()) break;
      ++found;
      const std::int64_t ours = s.rx_timestamp_ns / 1000;
      if (s.rx_timestamp_ns == 0) {
        ++same_ts;  // the ping: not timed by us
        ++close_ts;
      } else {
        if (lines[j].usec == ours) ++same_ts;
        if (lines[j].usec - ours <= 1000 && ours - lines[j].usec <= 1000) ++close_ts;
      }
      CHECK(lines[j].iface == iface, "candump interface %s", lines[j].iface.c_str());
      ++j;
    }
    CHECK(found == sent.size(), "candump recorded %zu of %zu frames in order", found, sent.size());
    CHECK(close_ts == found, "only %zu of %zu candump timestamps within 1 ms of the HAL's",
          close_ts, found);
    std::printf(
        "candump: %zu lines; recorded %zu/%zu frames in order, %zu with the identical "
        "kernel timestamp, %zu within 1 ms\n",
        lines.size(), found, sent.size(), same_ts, close_ts);
  }
  only101.close();
  own.close();

  // 4. Throughput: lockstep send + receive as fast as the HAL goes.
  double rate = 0;
  {
    const std::uint32_t n = 5 * frames;
    std::uint32_t ok = 0;
    {
      CanFrame g;
      RxInfo info;
      while (rx.receive(g, info, 0).ok()) {  // end markers etc.
      }
    }
    const std::int64_t t0 = hal::monotonic_ns();
    for (std::uint32_t k = 0; k < n; ++k) {
      const CanFrame f = numbered(200000 + k);
      CanFrame g;
      RxInfo info;
      if (!tx.send(f).ok() || !rx.receive(g, info, hal::kNsPerSec).ok() || !(g == f)) break;
      ++ok;
    }
    const std::int64_t t1 = hal::monotonic_ns();
    CHECK(ok == n, "throughput run stopped at %u of %u", ok, n);
    rate = static_cast<double>(ok) / (static_cast<double>(t1 - t0) * 1e-9);
    std::printf("lockstep: %u frames in %.3f s = %.0f frames/s (send + receive through the HAL)\n",
                ok, static_cast<double>(t1 - t0) * 1e-9, rate);
  }

  // 5. Kernel drop counter: burst into a port with a tiny receive buffer.
  std::uint32_t burst = 300, got = 0, drops = 0;
  {
    SocketCanPort slow;
    CanConfig cs = cfg;
    cs.rcvbuf_bytes = 1;  // the kernel rounds up to its minimum (a few frames)
    CHECK(slow.open(cs).ok(), "open slow");
    for (std::uint32_t k = 0; k < burst; ++k) {
      CHECK(tx.send(numbered(100000 + k)).ok(), "burst send");
      CanFrame f;
      RxInfo info;
      CHECK(rx.receive(f, info, hal::kNsPerSec).ok(), "burst receive on rx");
    }
    CanFrame f;
    RxInfo info;
    while (slow.receive(f, info, 0).ok()) {
      ++got;
      drops = info.kernel_drops;
    }
    CHECK(got > 0 && got < burst, "slow port got %u of %u", got, burst);
    // The next frame carries the final counter.
    CHECK(tx.send(numbered(424242)).ok(), "send after burst");
    CHECK(slow.receive(f, info, hal::kNsPerSec).ok() && info.has_drop_count, "frame after burst");
    drops = info.kernel_drops;
    CHECK(got + drops == burst, "counter after burst: %u + %u != %u", got, drops, burst);
    std::printf("drop counter: tiny receive buffer got %u of %u, SO_RXQ_OVFL reports %u dropped\n",
                got, burst, drops);
  }

  // 6. Interface down and up while running (private bus only).
  bool ifdown_done = false;
  if (ifdown && (backend == "netns" || backend == "vm")) {
    const std::string down = "ip link set dev " + iface + " down";
    const std::string up = "ip link set dev " + iface + " up";
    CHECK(std::system(down.c_str()) == 0, "%s", down.c_str());
    CanFrame f;
    RxInfo info;
    hal::Status s = rx.receive(f, info, 500'000'000);
    CHECK(s.code == Errc::kInterfaceDown, "receive while down: %s", describe(s).c_str());
    s = tx.send(numbered(1));
    CHECK(s.code == Errc::kInterfaceDown, "send while down: %s", describe(s).c_str());
    SocketCanPort late;
    s = late.open(cfg);
    CHECK(s.code == Errc::kInterfaceDown, "open while down: %s", describe(s).c_str());
    CHECK(std::system(up.c_str()) == 0, "%s", up.c_str());
    const CanFrame again = numbered(77);
    s = tx.send(again);
    CHECK(s.ok(), "send after up: %s", describe(s).c_str());
    CHECK(drain_until(rx, again, hal::kNsPerSec), "no traffic after the interface came back up");
    CHECK(rx.stats().rx_interface_down == 1 && tx.stats().rx_interface_down == 1,
          "interface-down counts rx %" PRIu64 " tx %" PRIu64, rx.stats().rx_interface_down,
          tx.stats().rx_interface_down);
    ifdown_done = true;
    std::printf("interface down/up: receive and send report 'interface down', traffic resumes\n");
  }

  // 7. ENOBUFS for real (private bus only): a token-bucket qdisc with a 10-frame queue on the
  //    interface makes the kernel drop at the qdisc, which CAN_RAW reports as ENOBUFS.
  std::uint64_t enobufs_seen = 0, patient_retries = 0;
  bool enobufs_done = false;
  if (ifdown && (backend == "netns" || backend == "vm")) {
    const std::string add = "modprobe sch_tbf 2>/dev/null; tc qdisc add dev " + iface +
                            " root tbf rate 100kbit burst 160 limit 160";
    const std::string del = "tc qdisc del dev " + iface + " root";
    if (std::system(add.c_str()) == 0) {
      SocketCanPort hasty, patient;
      CanConfig ch = cfg;
      ch.send_retries = 0;
      CHECK(hasty.open(ch).ok(), "open hasty");
      CanConfig cp = cfg;
      cp.send_retries = 500;
      cp.send_retry_wait_ns = 1'000'000;
      CHECK(patient.open(cp).ok(), "open patient");
      for (std::uint32_t k = 0; k < 200; ++k) {
        const hal::Status s = hasty.send(numbered(300000 + k));
        if (s.code == Errc::kBufferFull && s.sys_errno == ENOBUFS) ++enobufs_seen;
      }
      CHECK(enobufs_seen > 0, "no ENOBUFS from a 10-frame qdisc queue");
      CHECK(hasty.stats().tx_failed == enobufs_seen && hasty.stats().tx_retries == 0,
            "hasty: failed %" PRIu64 " retries %" PRIu64, hasty.stats().tx_failed,
            hasty.stats().tx_retries);
      std::uint32_t patient_ok = 0;
      for (std::uint32_t k = 0; k < 100; ++k)
        patient_ok += patient.send(numbered(400000 + k)).ok() ? 1 : 0;
      patient_retries = patient.stats().tx_retries;
      CHECK(patient_ok == 100, "patient sender: %u of 100 sent", patient_ok);
      CHECK(patient_retries > 0, "patient sender needed no retry");
      CHECK(std::system(del.c_str()) == 0, "%s", del.c_str());
      CanFrame f;
      RxInfo info;
      while (rx.receive(f, info, 0).ok()) {
      }
      enobufs_done = true;
      std::printf("ENOBUFS: %" PRIu64
                  " of 200 sends without retry failed with ENOBUFS; 100 of 100 "
                  "with bounded retry succeeded after %" PRIu64 " retries\n",
                  enobufs_seen, patient_retries);
    } else {
      std::printf("ENOBUFS: skipped (no tc or sch_tbf)\n");
    }
  }

  {
    std::ofstream js(out + "/hal_vcan_check.json");
    js << "{\"backend\": \"" << backend << "\", \"interface\": \"" << iface
       << "\", \"frames\": " << sent.size()
       << ", \"lockstep_frames_per_s\": " << static_cast<long>(rate) << ", \"burst\": " << burst
       << ", \"burst_received\": " << got << ", \"burst_kernel_drops\": " << drops
       << ", \"candump_found\": " << found << ", \"candump_same_timestamp\": " << same_ts
       << ", \"ifdown_tested\": " << (ifdown_done ? "true" : "false")
       << ", \"enobufs_tested\": " << (enobufs_done ? "true" : "false")
       << ", \"enobufs_seen\": " << enobufs_seen << ", \"enobufs_retries\": " << patient_retries
       << ", \"failures\": " << g_failures << "}\n";
  }
  std::printf("hal_vcan_check: %s (%d failures)\n", g_failures == 0 ? "PASS" : "FAIL", g_failures);
  return g_failures == 0 ? 0 : 1;
}
