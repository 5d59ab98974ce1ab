// imptrack-fault-proxy: a CAN gateway between the plant's bus (side A, e.g. vcan0) and the
// firmware's bus (side B, e.g. vcan1) that forwards every frame in both directions and injects
// configurable, seeded, deterministic faults. Used by the fault campaign (tests/fault/).
//
//   a2b: plant -> firmware (REFERENCE 0x071, SENSOR 0x101, SYNC 0x070)
//   b2a: firmware -> plant (COMMAND 0x180, STATUS 0x6F0)
//
// Time base: "plant time" = (SENSOR frames seen on side A) / --rate. Every fault window and
// burst start is given in plant time, so the injected pattern depends only on the frame
// sequence, not on scheduling. Random decisions are a pure function of (seed, fault kind,
// direction, ID, per-ID frame index) (a counter-based generator, splitmix64), so enabling one
// fault does not change the pattern of another and a rerun with the same seed injects the same
// faults into the same frames.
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
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <climits>
#include <cstring>
#include <ctime>
#include <map>
#include <queue>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "imptrack/hal/clock.hpp"
#include "imptrack/hal/socketcan.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/sil/cli.hpp"
#include "imptrack/sil/runtime.hpp"

namespace {

namespace hal = imptrack::hal;
namespace proto = imptrack::protocol;

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

constexpr int kA2B = 0, kB2A = 1;
const char* dir_name(int d) { return d == kA2B ? "a2b" : "b2a"; }

// Fault kinds, as streams of the counter-based generator.
enum Stream : std::uint64_t { kDrop = 1, kDup = 2, kFlip = 3, kFlipBit = 4, kJitter = 5, kFlood = 6 };

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
std::uint64_t draw(std::uint64_t seed, std::uint64_t stream, int dir, std::uint32_t id,
                   std::uint64_t index) {
  std::uint64_t h = splitmix64(seed);
  h = splitmix64(h ^ stream);
  h = splitmix64(h ^ static_cast<std::uint64_t>(dir));
  h = splitmix64(h ^ id);
  return splitmix64(h ^ index);
}
double u01(std::uint64_t r) { return static_cast<double>(r >> 11) * 0x1.0p-53; }

struct Rule {
  int dir = -1;            // -1 both
  std::int64_t id = -1;    // -1 any
  double p = 0.0;
  double t = 0.0;          // burst: start, plant time s
  long n = 0;              // burst: frames
  bool matches(int d, std::uint32_t fid) const {
    if (id < 0 && fid == proto::SyncMsg::kId) return false;  // '*' spares the time base
    return (dir < 0 || dir == d) && (id < 0 || static_cast<std::uint32_t>(id) == fid);
  }
};

const imptrack::sil::Checker kCheck("imptrack-fault-proxy");

[[noreturn]] void usage_error(const std::string& msg) { kCheck.usage(msg); }

// Allowed ranges: one table for --help and for the checks.
namespace lim {
using imptrack::sil::Range;
constexpr Range kRate{1.0, 1e5, "Hz"};
constexpr Range kPlantTime{0.0, 1e6, "s of plant time"};
constexpr Range kDelayUs{0.0, 1e6, "us"};
constexpr Range kTimeScale{0.01, 1000.0, ""};
constexpr Range kFloodFactor{0.0, 1000.0, ""};
constexpr Range kIdleTimeout{0.1, 86400.0, "s"};
constexpr Range kProbability{0.0, 1.0, ""};
constexpr Range kBurstFrames{1, 1e9, "frames"};
// SENSOR's Position signal range: a value beyond it cannot be encoded.
constexpr Range kRangeSensor{-0.2097152, 0.2097151, "m"};
}  // namespace lim

std::vector<std::string> split(const std::string& s, char c) {
  std::vector<std::string> out;
  std::string cur;
  for (char ch : s) {
    if (ch == c) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += ch;
    }
  }
  out.push_back(cur);
  return out;
}

double to_double(const std::string& s, const char* what) {
  try {
    std::size_t used = 0;
    const double v = std::stod(s, &used);
    if (used != s.size()) throw std::invalid_argument(s);
    return v;
  } catch (const std::exception&) {
    usage_error(std::string(what) + ": not a number: '" + s + "'");
  }
}

void parse_dir_id(const std::string& d, const std::string& i, Rule& r, const char* what) {
  if (d == "a2b") r.dir = kA2B;
  else if (d == "b2a") r.dir = kB2A;
  else if (d == "both") r.dir = -1;
  else usage_error(std::string(what) + ": direction must be a2b, b2a or both: '" + d + "'");
  if (i == "*") {
    r.id = -1;
  } else {
    try {
      std::size_t used = 0;
      r.id = static_cast<std::int64_t>(std::stoul(i, &used, 0));
      if (used != i.size() || r.id > 0x1FFFFFFF) throw std::invalid_argument(i);
    } catch (const std::exception&) {
      usage_error(std::string(what) + ": bad ID '" + i + "'");
    }
  }
}

Rule parse_prob_rule(const std::string& s, const char* what) {
  const auto f = split(s, ':');
  if (f.size() != 3) usage_error(std::string(what) + " wants DIR:ID:P, got '" + s + "'");
  Rule r;
  parse_dir_id(f[0], f[1], r, what);
  r.p = to_double(f[2], what);
  kCheck.real((std::string(what) + " P").c_str(), r.p, lim::kProbability);
  return r;
}

Rule parse_burst(const std::string& s) {
  const auto f = split(s, ':');
  if (f.size() != 4) usage_error("--burst wants DIR:ID:T:N, got '" + s + "'");
  Rule r;
  parse_dir_id(f[0], f[1], r, "--burst");
  r.t = to_double(f[2], "--burst T");
  kCheck.real("--burst T", r.t, lim::kPlantTime);
  unsigned long long n = 0;
  if (!imptrack::sil::parse_unsigned(f[3], n)) {
    usage_error("--burst N must be an integer in " + imptrack::sil::range_text(lim::kBurstFrames) +
                ", got '" + f[3] + "'");
  }
  kCheck.integer("--burst N", static_cast<long long>(std::min<unsigned long long>(n, LLONG_MAX)),
                 lim::kBurstFrames);
  r.n = static_cast<long>(n);
  return r;
}

struct Counts {
  std::uint64_t received = 0, forwarded = 0, dropped_random = 0, dropped_burst = 0, delayed = 0,
                duplicated = 0, corrupted = 0, stuck = 0, out_of_range = 0, send_failures = 0;
  nlohmann::json to_json() const {
    return {{"received", received},         {"forwarded", forwarded},
            {"dropped_random", dropped_random}, {"dropped_burst", dropped_burst},
            {"delayed", delayed},           {"duplicated", duplicated},
            {"corrupted", corrupted},       {"stuck", stuck},
            {"out_of_range", out_of_range}, {"send_failures", send_failures}};
  }
};

struct Pending {
  std::int64_t release_ns;  // CLOCK_MONOTONIC
  std::uint64_t seq;
  int dir;
  hal::CanFrame frame;
  bool corrupted;
  bool operator>(const Pending& o) const {
    return release_ns != o.release_ns ? release_ns > o.release_ns : seq > o.seq;
  }
};

struct Event {
  std::string kind;
  int dir;
  std::uint32_t id;
  long step;
  std::int64_t first_rx_realtime_ns = 0, last_rx_realtime_ns = 0;
  long first_step = -1, last_step = -1;
  long frames = 0;
};

}  // namespace

int main(int argc, char** argv) {
  std::string bus_a = "vcan0", bus_b = "vcan1", json_path;
  double time_scale = 1.0;  // wall seconds per plant second (the plant's --time-scale)
  bool flood_plant_time = false;
  bool pace_order = false;
  double rate_hz = 1000.0, from_s = 0.0, until_s = 1e30, idle_timeout_s = 30.0;
  std::uint64_t seed = 1;
  std::vector<std::string> drop_specs, burst_specs, dup_specs, flip_specs;
  double jitter_us = 0.0, dup_delay_us = 0.0, flood_factor = 0.0;
  std::string flood_side = "both";
  bool stuck = false;
  double range_pos = 0.0;
  bool range = false;

  using imptrack::sil::with_range;
  imptrack::sil::LaunchOptions launch;
  CLI::App app{"imptrack fault-injecting CAN gateway (plant bus A <-> firmware bus B)"};
  app.add_option("--plant-bus", bus_a, "side A: the plant's interface")->capture_default_str();
  app.add_option("--fw-bus", bus_b, "side B: the firmware's interface (not side A's)")
      ->capture_default_str();
  app.add_option("--rate", rate_hz,
                 with_range("control rate (plant time = SENSOR frames / rate)", lim::kRate))
      ->capture_default_str();
  app.add_option("--seed", seed, "seed of every random decision")->capture_default_str();
  app.add_option("--from", from_s, with_range("fault window start", lim::kPlantTime))
      ->capture_default_str();
  auto* until_opt = app.add_option(
      "--until", until_s, with_range("fault window end, after --from (default: none)", lim::kPlantTime));
  app.add_option("--drop", drop_specs, "DIR:ID:P random drop, P in [0, 1] (repeatable)");
  app.add_option("--burst", burst_specs,
                 "DIR:ID:T:N drop N consecutive frames from plant time T, T in " +
                     imptrack::sil::range_text(lim::kPlantTime) + ", N in " +
                     imptrack::sil::range_text(lim::kBurstFrames) + " (repeatable)");
  app.add_option("--jitter-us", jitter_us,
                 with_range("delay every frame by U(0, J), per-ID order kept", lim::kDelayUs));
  app.add_option("--duplicate", dup_specs, "DIR:ID:P duplicate, P in [0, 1] (repeatable)");
  app.add_option("--duplicate-delay-us", dup_delay_us, with_range("delay of the copy", lim::kDelayUs))
      ->capture_default_str();
  app.add_option("--bitflip", flip_specs, "DIR:ID:P flip one data bit, P in [0, 1] (repeatable)");
  app.add_flag("--stuck-sensor", stuck, "SENSOR values frozen in the window (valid CRC, counter advances)");
  auto* ro = app.add_option("--range-sensor", range_pos,
                            with_range("SENSOR position forced to this value", lim::kRangeSensor));
  app.add_option("--time-scale", time_scale,
                 with_range("wall-clock seconds per plant second (the plant's --time-scale): "
                            "scales the flood",
                            lim::kTimeScale));
  app.add_flag("--pace-order", pace_order,
               "bus-paced runs: SYNC (a2b) and STATUS (b2a) close a cycle and are never released "
               "before an earlier frame of their direction (delays stay within the cycle)");
  app.add_flag("--flood-plant-time", flood_plant_time,
               "flood F frames per SENSOR (plant step) instead of on the wall clock (bus-paced "
               "runs, where the wall-clock frame rate is whatever the host allows)");
  app.add_option("--flood-factor", flood_factor,
                 with_range("foreign-ID frames at this multiple of --rate", lim::kFloodFactor));
  app.add_option("--flood-side", flood_side, "a | b | both")
      ->check(CLI::IsMember({"a", "b", "both"}))
      ->capture_default_str();
  app.add_option("--idle-timeout", idle_timeout_s,
                 with_range("exit after this long without a frame", lim::kIdleTimeout))
      ->capture_default_str();
  app.add_option("--json", json_path,
                 "write what was injected as JSON (as PATH.partial, renamed at exit)");
  launch.add_to(app);
  kCheck.parse(app, argc, argv);
  range = ro->count() > 0;
  kCheck.interface("--plant-bus", bus_a);
  kCheck.interface("--fw-bus", bus_b);
  if (bus_a == bus_b) {
    // Every forwarded frame would be received again on the same bus and forwarded again: a
    // storm that saturates the interface.
    usage_error("--plant-bus and --fw-bus must be two different interfaces, got '" + bus_a +
                "' for both");
  }
  kCheck.real("--rate", rate_hz, lim::kRate);
  kCheck.real("--from", from_s, lim::kPlantTime);
  const bool until_given = until_opt->count() > 0;
  if (until_given) {
    kCheck.real("--until", until_s, lim::kPlantTime);
    if (!(until_s > from_s)) {
      usage_error("--until must be after --from (" + imptrack::sil::format_number(from_s) +
                  " s), got " + imptrack::sil::format_number(until_s));
    }
  }
  kCheck.real("--jitter-us", jitter_us, lim::kDelayUs);
  kCheck.real("--duplicate-delay-us", dup_delay_us, lim::kDelayUs);
  kCheck.real("--time-scale", time_scale, lim::kTimeScale);
  kCheck.real("--flood-factor", flood_factor, lim::kFloodFactor);
  kCheck.real("--idle-timeout", idle_timeout_s, lim::kIdleTimeout);
  if (range) kCheck.real("--range-sensor", range_pos, lim::kRangeSensor);
  if (stuck && range) usage_error("--stuck-sensor and --range-sensor exclude each other");
  if (flood_plant_time && !(flood_factor > 0)) usage_error("--flood-plant-time needs --flood-factor");
  launch.check(kCheck);

  std::vector<Rule> drops, bursts, dups, flips;
  for (const auto& s : drop_specs) drops.push_back(parse_prob_rule(s, "--drop"));
  for (const auto& s : burst_specs) bursts.push_back(parse_burst(s));
  for (const auto& s : dup_specs) dups.push_back(parse_prob_rule(s, "--duplicate"));
  for (const auto& s : flip_specs) flips.push_back(parse_prob_rule(s, "--bitflip"));
  // The JSON file is created now: an unwritable path is bad input, found before the buses.
  imptrack::sil::OutputFile json_out;
  std::string err;
  if (!json_path.empty() && !json_out.open(json_path, err)) usage_error("--json: " + err);

  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  const imptrack::sil::RealtimeReport realtime = launch.apply_realtime("imptrack-fault-proxy");

  hal::SocketCanPort port[2];
  const std::string names[2] = {bus_a, bus_b};
  for (int d = 0; d < 2; ++d) {
    hal::CanConfig cfg;
    cfg.interface = names[d].c_str();
    cfg.rcvbuf_bytes = 1 << 20;
    cfg.error_mask = 0;  // error frames are not forwarded
    if (const hal::Status s = port[d].open(cfg); !s.ok()) {
      std::fprintf(stderr, "imptrack-fault-proxy: cannot open %s: %s (%s, errno %d %s)\n",
                   names[d].c_str(), hal::to_string(s.code), s.op, s.sys_errno,
                   std::strerror(s.sys_errno));
      return imptrack::sil::kExitBus;
    }
  }
  launch.signal_ready("imptrack-fault-proxy");  // both ports open: forwarding starts now

  Counts total[2];
  std::map<std::uint32_t, Counts> per_id[2];
  std::map<std::uint32_t, std::uint64_t> frame_index[2];  // per-ID frame counter
  std::map<std::uint32_t, std::int64_t> last_release[2];  // per-ID order under jitter
  std::vector<long> burst_left(bursts.size(), -1);        // -1 not started, 0 done
  std::vector<Event> burst_events(bursts.size());
  Event window_event{"window", -1, 0, 0};
  Event stuck_event{"stuck_sensor", kA2B, proto::SensorMsg::kId, 0};
  Event range_event{"sensor_out_of_range", kA2B, proto::SensorMsg::kId, 0};
  proto::SensorMsg stuck_value{};
  bool have_stuck = false;
  std::uint64_t flood_sent[2] = {0, 0}, flood_failed[2] = {0, 0};
  long step = -1;  // plant step of the latest SENSOR seen on A
  std::priority_queue<Pending, std::vector<Pending>, std::greater<>> queue;
  std::uint64_t seq = 0;
  std::uint64_t flood_index = 0;
  std::int64_t first_frame_rt = 0;
  const std::int64_t jitter_ns = static_cast<std::int64_t>(jitter_us * 1e3);
  const std::int64_t dup_delay_ns = static_cast<std::int64_t>(dup_delay_us * 1e3);
  const std::int64_t flood_period_ns =
      flood_factor > 0 ? static_cast<std::int64_t>(1e9 * time_scale / (flood_factor * rate_hz) + 0.5)
                       : 0;
  std::int64_t next_flood_ns = 0;
  std::int64_t last_rx_mono = hal::monotonic_ns();
  const std::int64_t idle_ns = static_cast<std::int64_t>(idle_timeout_s * 1e9);
  const long from_step = static_cast<long>(from_s * rate_hz + 0.5);
  const long until_step = !until_given ? LONG_MAX : static_cast<long>(until_s * rate_hz + 0.5);
  auto in_window = [&] { return step >= from_step && step < until_step; };

  auto send_to = [&](int dir, const hal::CanFrame& f, bool corrupted) {
    const int out = dir == kA2B ? 1 : 0;
    auto& pc = per_id[dir][f.id];
    if (port[out].send(f).ok()) {
      ++total[dir].forwarded;
      ++pc.forwarded;
      if (corrupted) {
        ++total[dir].corrupted;
        ++pc.corrupted;
      }
    } else {
      ++total[dir].send_failures;
      ++pc.send_failures;
    }
  };
  std::int64_t last_release_dir[2] = {0, 0};
  auto enqueue = [&](int dir, const hal::CanFrame& f, bool corrupted, std::int64_t delay_ns) {
    const std::int64_t now = hal::monotonic_ns();
    std::int64_t rel = now + delay_ns;
    auto& lr = last_release[dir][f.id];
    if (rel < lr) rel = lr;  // keep per-ID order
    // Bus-paced runs: the frame closing a cycle (SYNC towards the firmware, STATUS towards
    // the plant) never overtakes an earlier frame of its direction.
    const bool closes_cycle = (dir == kA2B && f.id == proto::SyncMsg::kId) ||
                              (dir == kB2A && f.id == proto::StatusMsg::kId);
    if (pace_order && closes_cycle && rel < last_release_dir[dir]) rel = last_release_dir[dir];
    if (rel > last_release_dir[dir]) last_release_dir[dir] = rel;
    lr = rel;
    if (rel <= now && queue.empty()) {
      send_to(dir, f, corrupted);
    } else {
      queue.push({rel, seq++, dir, f, corrupted});
    }
  };
  auto note = [](Event& e, const hal::RxInfo& info, long st) {
    if (e.frames == 0) {
      e.first_rx_realtime_ns = info.timestamp_ns;
      e.first_step = st;
    }
    e.last_rx_realtime_ns = info.timestamp_ns;
    e.last_step = st;
    ++e.frames;
  };

  const bool flood_on = flood_factor > 0;
  const bool flood_a = flood_on && (flood_side == "a" || flood_side == "both");
  const bool flood_b = flood_on && (flood_side == "b" || flood_side == "both");
  // One flood frame per flooded side: a random foreign ID (never the protocol's), DLC 0..8.
  auto flood_round = [&] {
    for (int side = 0; side < 2; ++side) {
      if ((side == 0 && !flood_a) || (side == 1 && !flood_b)) continue;
      const std::uint64_t r = draw(seed, kFlood, side, 0, flood_index);
      hal::CanFrame f;
      do {
        f.id = static_cast<std::uint32_t>(splitmix64(r + f.id) % 0x800u);
      } while (f.id == proto::ReferenceMsg::kId || f.id == proto::SensorMsg::kId ||
               f.id == proto::CommandMsg::kId || f.id == proto::StatusMsg::kId ||
               f.id == proto::SyncMsg::kId);
      f.len = static_cast<std::uint8_t>((r >> 16) % 9u);
      const std::uint64_t data = splitmix64(r ^ 0x5555);
      for (int i = 0; i < 8; ++i) f.data[i] = static_cast<std::uint8_t>(data >> (8 * i));
      if (port[side].send(f).ok()) {
        ++flood_sent[side];
      } else {
        ++flood_failed[side];
      }
    }
    ++flood_index;
  };
  // Wall-clock flood (real-time runs): F x the frame rate on the wall clock.
  auto flood = [&](std::int64_t now) {
    if (!flood_on || flood_plant_time) return;
    if (!in_window()) {
      next_flood_ns = 0;
      return;
    }
    if (next_flood_ns == 0) next_flood_ns = now;
    while (next_flood_ns <= now) {
      flood_round();
      next_flood_ns += flood_period_ns;
    }
  };

  auto handle = [&](int dir, hal::CanFrame f, const hal::RxInfo& info) {
    if (first_frame_rt == 0) first_frame_rt = info.timestamp_ns;
    if (dir == kA2B && f.id == proto::SensorMsg::kId && !f.extended) {
      ++step;
      // Plant-time flood (bus-paced runs): F frames per plant step inside the window.
      if (flood_on && flood_plant_time && in_window()) {
        for (long i = 0; i < std::lround(flood_factor); ++i) flood_round();
      }
    }
    auto& tc = total[dir];
    auto& pc = per_id[dir][f.id];
    ++tc.received;
    ++pc.received;
    const std::uint64_t idx = frame_index[dir][f.id]++;
    const bool win = in_window();

    // Bursts: by plant time, outside the window logic.
    for (std::size_t i = 0; i < bursts.size(); ++i) {
      const Rule& b = bursts[i];
      if (!b.matches(dir, f.id)) continue;
      if (burst_left[i] < 0 && step >= static_cast<long>(b.t * rate_hz + 0.5)) {
        burst_left[i] = b.n;
        burst_events[i] = Event{"burst", b.dir, static_cast<std::uint32_t>(b.id), step};
      }
      if (burst_left[i] > 0) {
        --burst_left[i];
        note(burst_events[i], info, step);
        ++tc.dropped_burst;
        ++pc.dropped_burst;
        return;
      }
    }
    if (!win) {
      enqueue(dir, f, false, 0);
      return;
    }
    bool touched = false;
    for (const Rule& r : drops) {
      if (r.matches(dir, f.id) && u01(draw(seed, kDrop, dir, f.id, idx)) < r.p) {
        ++tc.dropped_random;
        ++pc.dropped_random;
        note(window_event, info, step);
        return;
      }
    }
    if (dir == kA2B && f.id == proto::SensorMsg::kId && (stuck || range) && !f.extended) {
      proto::SensorMsg m;
      if (proto::decode(f.data.data(), f.len, m) == proto::DecodeError::kOk) {
        if (stuck) {
          if (!have_stuck) {
            stuck_value = m;
            have_stuck = true;
          }
          proto::SensorMsg s = stuck_value;
          s.counter = m.counter;
          proto::Payload p{};
          proto::encode(s, p);
          std::memcpy(f.data.data(), p, proto::kFrameLen);
          ++tc.stuck;
          ++pc.stuck;
          note(stuck_event, info, step);
        } else {
          m.position = proto::SensorMsg::kPosition.to_raw(range_pos);
          proto::Payload p{};
          proto::encode(m, p);
          std::memcpy(f.data.data(), p, proto::kFrameLen);
          ++tc.out_of_range;
          ++pc.out_of_range;
          note(range_event, info, step);
        }
        touched = true;
      }
    }
    bool corrupted = false;
    for (const Rule& r : flips) {
      if (f.len > 0 && r.matches(dir, f.id) && u01(draw(seed, kFlip, dir, f.id, idx)) < r.p) {
        const auto bit = draw(seed, kFlipBit, dir, f.id, idx) % (8u * f.len);
        f.data[bit / 8] = static_cast<std::uint8_t>(f.data[bit / 8] ^ (1u << (bit % 8)));
        corrupted = true;
        touched = true;
        break;
      }
    }
    std::int64_t delay = 0;
    if (jitter_ns > 0) {
      delay = static_cast<std::int64_t>(u01(draw(seed, kJitter, dir, f.id, idx)) *
                                        static_cast<double>(jitter_ns));
      ++tc.delayed;
      ++pc.delayed;
      touched = true;
    }
    enqueue(dir, f, corrupted, delay);
    for (const Rule& r : dups) {
      if (r.matches(dir, f.id) && u01(draw(seed, kDup, dir, f.id, idx)) < r.p) {
        ++tc.duplicated;
        ++pc.duplicated;
        enqueue(dir, f, corrupted, delay + dup_delay_ns);  // a corrupted copy counts again
        touched = true;
        break;
      }
    }
    if (touched) note(window_event, info, step);
  };


  pollfd fds[2] = {{port[0].fd(), POLLIN, 0}, {port[1].fd(), POLLIN, 0}};
  while (!g_stop.load()) {
    std::int64_t now = hal::monotonic_ns();
    while (!queue.empty() && queue.top().release_ns <= now) {
      const Pending p = queue.top();
      queue.pop();
      send_to(p.dir, p.frame, p.corrupted);
    }
    flood(now);
    std::int64_t wake = now + 100'000'000;  // 100 ms, to see signals and the idle timeout
    if (!queue.empty()) wake = std::min(wake, queue.top().release_ns);
    if (next_flood_ns > 0) wake = std::min(wake, next_flood_ns);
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
        handle(d, f, info);
      }
    }
    now = hal::monotonic_ns();
    if (any) last_rx_mono = now;
    if (now - last_rx_mono > idle_ns) break;
  }
  while (!queue.empty()) {  // flush what is still delayed
    const Pending p = queue.top();
    queue.pop();
    send_to(p.dir, p.frame, p.corrupted);
  }

  auto ev_json = [](const Event& e) {
    return nlohmann::json{{"kind", e.kind},
                          {"dir", e.dir < 0 ? "both" : dir_name(e.dir)},
                          {"id", e.id},
                          {"frames", e.frames},
                          {"first_step", e.first_step},
                          {"last_step", e.last_step},
                          {"first_rx_realtime_ns", e.first_rx_realtime_ns},
                          {"last_rx_realtime_ns", e.last_rx_realtime_ns}};
  };
  nlohmann::json j;
  j["config"] = {{"plant_bus", bus_a},   {"fw_bus", bus_b},         {"rate_hz", rate_hz}, {"time_scale", time_scale},
                 {"seed", seed},         {"from_s", from_s},        {"until_s", until_given ? until_s : -1.0},
                 {"from_step", from_step}, {"until_step", until_step == LONG_MAX ? -1 : until_step},
                 {"drop", drop_specs},   {"burst", burst_specs},    {"jitter_us", jitter_us},
                 {"jitter_keeps_per_id_order", true},
                 {"duplicate", dup_specs}, {"duplicate_delay_us", dup_delay_us},
                 {"bitflip", flip_specs}, {"stuck_sensor", stuck},
                 {"range_sensor_m", range ? range_pos : 0.0}, {"range_sensor", range},
                 {"flood_factor", flood_factor}, {"flood_plant_time", flood_plant_time}, {"pace_order", pace_order}, {"flood_side", flood_side}};
  for (int d = 0; d < 2; ++d) {
    nlohmann::json dj = total[d].to_json();
    nlohmann::json ids = nlohmann::json::object();
    for (const auto& [id, c] : per_id[d]) {
      char key[16];
      std::snprintf(key, sizeof key, "0x%03X", id);
      ids[key] = c.to_json();
    }
    dj["per_id"] = ids;
    j[dir_name(d)] = dj;
  }
  j["flood"] = {{"a_sent", flood_sent[0]}, {"b_sent", flood_sent[1]},
                {"a_failed", flood_failed[0]}, {"b_failed", flood_failed[1]},
                {"period_ns", flood_period_ns}};
  j["steps_seen"] = step + 1;
  j["first_frame_realtime_ns"] = first_frame_rt;
  j["kernel_drops"] = {{"a", port[0].stats().rx_kernel_drops}, {"b", port[1].stats().rx_kernel_drops}};
  nlohmann::json evs = nlohmann::json::array();
  for (const auto& e : burst_events) {
    if (e.frames > 0) evs.push_back(ev_json(e));
  }
  if (window_event.frames > 0) evs.push_back(ev_json(window_event));
  if (stuck_event.frames > 0) evs.push_back(ev_json(stuck_event));
  if (range_event.frames > 0) evs.push_back(ev_json(range_event));
  j["events"] = evs;
  j["realtime"] = imptrack::sil::to_json(realtime);
  int rc = imptrack::sil::kExitOk;
  if (json_out.is_open() && !imptrack::sil::write_and_commit(json_out, j.dump(2) + "\n", err)) {
    std::fprintf(stderr, "imptrack-fault-proxy: --json: %s\n", err.c_str());
    rc = imptrack::sil::kExitRunFailed;
  }
  std::fprintf(stderr,
               "imptrack-fault-proxy: steps %ld; a2b fwd %llu drop %llu+%llu corrupt %llu; b2a fwd "
               "%llu drop %llu+%llu corrupt %llu; flood %llu/%llu\n",
               step + 1, (unsigned long long)total[0].forwarded,
               (unsigned long long)total[0].dropped_random, (unsigned long long)total[0].dropped_burst,
               (unsigned long long)total[0].corrupted, (unsigned long long)total[1].forwarded,
               (unsigned long long)total[1].dropped_random, (unsigned long long)total[1].dropped_burst,
               (unsigned long long)total[1].corrupted, (unsigned long long)flood_sent[0],
               (unsigned long long)flood_sent[1]);
  return rc;
}
