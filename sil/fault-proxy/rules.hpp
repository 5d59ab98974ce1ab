// The fault proxy's rules: what imptrack-fault-proxy does to each frame, with no socket in it.
//
// The Engine is driven by the frames the proxy receives (with their side, kernel receive
// timestamp and a monotonic clock value) and by the clock alone (delayed frames, the wall-clock
// flood); it answers with the frames to transmit, in order, and keeps the counts and events the
// proxy's --json reports. Given the same configuration, frames and clock values it gives the same
// answers: every random decision is a pure function of (seed, fault kind, direction, ID, per-ID
// frame index), a counter-based generator (splitmix64), so enabling one fault does not change
// the pattern of another and a rerun with the same seed faults the same frames.
//
// Time base: "plant time" = (SENSOR frames seen on side A) / rate. Every fault window and burst
// start is given in plant time, so the injected pattern depends only on the frame sequence, not
// on scheduling.
//
// Rule specs (--drop, --burst, --duplicate, --bitflip) are parsed here too, returning a one-line
// error instead of exiting, so the checks can be tested; the program turns an error into exit 2.
#pragma once

#include <climits>
#include <cstdint>
#include <map>
#include <optional>
#include <queue>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "imptrack/hal/can.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/sil/cli.hpp"

namespace imptrack::fault_proxy {

// Directions; a direction's frames arrive on port `dir` and leave on port `1 - dir`.
constexpr int kA2B = 0;  // plant -> firmware (REFERENCE 0x071, SENSOR 0x101, SYNC 0x070)
constexpr int kB2A = 1;  // firmware -> plant (COMMAND 0x180, STATUS 0x6F0)
const char* dir_name(int dir);

// Fault kinds, as streams of the counter-based generator.
enum Stream : std::uint64_t {
  kDrop = 1,
  kDup = 2,
  kFlip = 3,
  kFlipBit = 4,
  kJitter = 5,
  kFlood = 6
};

std::uint64_t splitmix64(std::uint64_t x);
// The random word of one decision.
std::uint64_t draw(std::uint64_t seed, std::uint64_t stream, int dir, std::uint32_t id,
                   std::uint64_t index);
// [0, 1) from the top 53 bits.
double u01(std::uint64_t r);

// Allowed ranges: one table for --help and for the checks.
namespace lim {
using imptrack::sil::Range;
inline constexpr Range kRate{1.0, 1e5, "Hz"};
inline constexpr Range kPlantTime{0.0, 1e6, "s of plant time"};
inline constexpr Range kDelayUs{0.0, 1e6, "us"};
inline constexpr Range kTimeScale{0.01, 1000.0, ""};
inline constexpr Range kFloodFactor{0.0, 1000.0, ""};
inline constexpr Range kIdleTimeout{0.1, 86400.0, "s"};
inline constexpr Range kProbability{0.0, 1.0, ""};
inline constexpr Range kBurstFrames{1, 1e9, "frames"};
// SENSOR's Position signal range: a value beyond it cannot be encoded.
inline constexpr Range kRangeSensor{-0.2097152, 0.2097151, "m"};
}  // namespace lim

// One --drop/--duplicate/--bitflip (p) or --burst (t, n) rule.
struct Rule {
  int dir = -1;          // -1 both
  std::int64_t id = -1;  // -1 any ('*')
  double p = 0.0;
  double t = 0.0;  // burst: start, plant time s
  long n = 0;      // burst: frames
  // '*' spares SYNC 0x070: in bus-paced runs SYNC stands in for the firmware's own cycle timer,
  // which a bus fault cannot take away; naming 0x070 faults it.
  bool matches(int d, std::uint32_t fid) const {
    if (id < 0 && fid == protocol::SyncMsg::kId) return false;
    return (dir < 0 || dir == d) && (id < 0 || static_cast<std::uint32_t>(id) == fid);
  }
};

// A parsed rule, or the one-line reason it was refused (naming the option and the allowed range).
struct ParsedRule {
  std::optional<Rule> rule;
  std::string error;
};
// DIR:ID:P, `what` the option's name ("--drop", "--duplicate", "--bitflip").
ParsedRule parse_prob_rule(const std::string& spec, const char* what);
// DIR:ID:T:N.
ParsedRule parse_burst(const std::string& spec);

enum class FloodSide { kA, kB, kBoth };

struct Config {
  double rate_hz = 1000.0;
  double time_scale = 1.0;  // wall seconds per plant second (the plant's --time-scale)
  std::uint64_t seed = 1;
  double from_s = 0.0;
  std::optional<double> until_s;  // none: the window never ends
  std::vector<Rule> drops, bursts, dups, flips;
  double jitter_us = 0.0;
  double dup_delay_us = 0.0;
  bool pace_order = false;
  bool stuck_sensor = false;
  std::optional<double> range_sensor_m;
  double flood_factor = 0.0;
  bool flood_plant_time = false;
  FloodSide flood_side = FloodSide::kBoth;
};

struct Counts {
  std::uint64_t received = 0, forwarded = 0, dropped_random = 0, dropped_burst = 0, delayed = 0,
                duplicated = 0, corrupted = 0, stuck = 0, out_of_range = 0, send_failures = 0;
  nlohmann::json to_json() const;
};

// A span of affected frames: the first and last frame's kernel receive time and plant step.
struct Event {
  std::string kind;
  int dir = -1;
  std::uint32_t id = 0;
  long step = 0;
  std::int64_t first_rx_realtime_ns = 0, last_rx_realtime_ns = 0;
  long first_step = -1, last_step = -1;
  long frames = 0;
  nlohmann::json to_json() const;
};

// A frame to transmit on port `port` (0 side A, 1 side B). A forwarded frame has dir >= 0 (the
// direction whose counts its send result goes to); a flood frame has dir == -1.
struct Transmit {
  int port = 0;
  int dir = -1;
  hal::CanFrame frame;
  bool corrupted = false;
};

class Engine {
 public:
  explicit Engine(Config cfg);

  // A frame received on port `dir` (kA2B: side A) with kernel receive timestamp rx_realtime_ns
  // (CLOCK_REALTIME, the clock of candump) at monotonic time now_ns. Appends the frames to send
  // now, in order; delayed ones are kept until release() or flush().
  void on_frame(int dir, hal::CanFrame f, std::int64_t rx_realtime_ns, std::int64_t now_ns,
                std::vector<Transmit>& out);
  // The frames due by now_ns, in release order, then the wall-clock flood up to now_ns.
  void on_clock(std::int64_t now_ns, std::vector<Transmit>& out);
  // Every frame still delayed (at exit).
  void flush(std::vector<Transmit>& out);
  // The earliest time on_clock has something to do (a release or a flood frame), if any.
  std::optional<std::int64_t> next_due_ns() const;
  // The outcome of sending t: forwarded / corrupted / send_failures, or the flood's counts.
  void sent(const Transmit& t, bool ok);

  const Config& config() const { return cfg_; }
  const Counts& total(int dir) const { return total_[dir]; }
  const std::map<std::uint32_t, Counts>& per_id(int dir) const { return per_id_[dir]; }
  std::uint64_t flood_sent(int side) const { return flood_sent_[side]; }
  std::uint64_t flood_failed(int side) const { return flood_failed_[side]; }
  std::int64_t flood_period_ns() const { return flood_period_ns_; }
  long steps_seen() const { return step_ + 1; }
  long from_step() const { return from_step_; }
  long until_step() const { return until_step_; }  // LONG_MAX: no end
  // The events that affected at least one frame: bursts, then window, stuck, out of range.
  std::vector<Event> events() const;
  // The results part of the proxy's --json: per-direction counts ("a2b", "b2a" with "per_id"),
  // "flood", "steps_seen", "first_frame_realtime_ns", "events". The program adds "config" and
  // "kernel_drops".
  nlohmann::json results_json() const;

 private:
  struct Pending {
    std::int64_t release_ns;  // the clock of on_frame / on_clock
    std::uint64_t seq;
    Transmit t;
    bool operator>(const Pending& o) const {
      return release_ns != o.release_ns ? release_ns > o.release_ns : seq > o.seq;
    }
  };

  bool in_window() const { return step_ >= from_step_ && step_ < until_step_; }
  void enqueue(int dir, const hal::CanFrame& f, bool corrupted, std::int64_t now_ns,
               std::int64_t delay_ns, std::vector<Transmit>& out);
  void flood_round(std::vector<Transmit>& out);
  static void note(Event& e, std::int64_t rx_realtime_ns, long step);

  Config cfg_;
  bool flood_on_, flood_a_, flood_b_;
  std::int64_t jitter_ns_, dup_delay_ns_, flood_period_ns_;
  long from_step_, until_step_;

  Counts total_[2];
  std::map<std::uint32_t, Counts> per_id_[2];
  std::map<std::uint32_t, std::uint64_t> frame_index_[2];  // per-ID frame counter
  std::map<std::uint32_t, std::int64_t> last_release_[2];  // per-ID order under jitter
  std::int64_t last_release_dir_[2] = {0, 0};
  std::vector<long> burst_left_;  // -1 not started, 0 done
  std::vector<Event> burst_events_;
  Event window_event_{"window", -1, 0, 0};
  Event stuck_event_{"stuck_sensor", kA2B, protocol::SensorMsg::kId, 0};
  Event range_event_{"sensor_out_of_range", kA2B, protocol::SensorMsg::kId, 0};
  protocol::SensorMsg stuck_value_{};
  bool have_stuck_ = false;
  std::uint64_t flood_sent_[2] = {0, 0}, flood_failed_[2] = {0, 0};
  long step_ = -1;  // plant step of the latest SENSOR seen on A
  std::priority_queue<Pending, std::vector<Pending>, std::greater<>> queue_;
  std::uint64_t seq_ = 0;
  std::uint64_t flood_index_ = 0;
  std::int64_t first_frame_rt_ = 0;
  std::int64_t next_flood_ns_ = 0;
};

}  // namespace imptrack::fault_proxy
