// Streaming timing analysis of a candump log: feed frames in log order, then ask for the report.
// Memory is bounded independently of the log length (see histogram.hpp for the percentile
// resolution); per-ID state is a few tens of KiB.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include <nlohmann/json.hpp>

#include "imptrack/timing/busload.hpp"
#include "imptrack/timing/candump.hpp"
#include "imptrack/timing/dbc.hpp"
#include "imptrack/timing/histogram.hpp"

namespace imptrack::timing {

// Where a counter lives in a frame.
struct CounterSpec {
  std::string name = "bits";  // signal name, or "bits" for a default bit position
  unsigned start_bit = 8;
  unsigned length = 4;
  ByteOrder order = ByteOrder::intel;
  [[nodiscard]] unsigned value(const Frame& f) const;
  static CounterSpec from_signal(const Signal& s);
};

struct AnalyzerConfig {
  std::uint32_t sensor_key = 0x101;  // Frame::key(): ID | kCanEffFlag for 29-bit IDs
  std::uint32_t command_key = 0x180;
  const Dbc* dbc = nullptr;  // optional; counters are then looked up by signal name
  std::string alive_counter_signal = "AliveCounter";  // per-ID loss/duplicate/reorder counter
  std::string command_counter_signal =
      "SensorCounter";  // in the command frame: echoed sensor counter
  CounterSpec default_alive{"bits", 8, 4, ByteOrder::intel};  // used without a DBC
  CounterSpec default_echo{"bits", 12, 4, ByteOrder::intel};  // used without a DBC
  std::optional<double> budget_us;                            // sensor-to-command deadline
  std::map<std::uint32_t, double> nominal_period_us;  // per key; otherwise inferred (median)
  BusConfig bus;
  double headroom = 0.70;       // fraction of the bus usable
  std::string interface;        // only this interface ("" = all)
  std::size_t max_listed = 20;  // malformed lines / gaps / worst latencies kept
  // Busiest-window bus load: the window lengths in seconds (1 s always, plus --window).
  std::vector<double> load_windows_s{1.0};
};

// The busiest window of a given length: max over every window (t - W, t] ending at a frame of
// the summed exact (and, separately, worst-case) time on the bus of the frames that end in it.
// Memory: one entry per frame inside the window.
class BusiestWindow {
 public:
  explicit BusiestWindow(double window_s);
  void add(std::int64_t ts_ns, std::int64_t exact_ps, std::int64_t worst_ps, std::uint64_t line);
  [[nodiscard]] nlohmann::json report(std::int64_t first_ns, std::int64_t last_ns) const;
  [[nodiscard]] double window_s() const { return window_s_; }

 private:
  struct Entry {
    std::int64_t ts, exact, worst;
  };
  double window_s_;
  std::int64_t window_ns_;
  std::deque<Entry> q_;
  std::int64_t sum_exact_ = 0, sum_worst_ = 0;  // picoseconds: exact sums, no drift
  std::int64_t max_exact_ = 0, max_worst_ = 0, max_end_ns_ = 0;
  std::uint64_t max_frames_ = 0, max_line_ = 0;
};

// Loss / duplicate / reordering from a modulo-2^n alive counter. A jump forward of up to 2^(n-1)
// counts the skipped values as lost; a value behind the newest by less than 2^(n-1) is a
// duplicate if already seen, otherwise a late (out-of-order) frame that is then no longer lost.
// A burst of 2^(n-1) or more consecutive lost frames aliases (8 frames for a 4-bit counter);
// the period gaps of the same ID reveal such bursts. After a long silence (`after_gap`: the
// caller's judgement, more than 2^(n-1) mean periods) a value that is not ahead of the newest is
// a restart of the sender (counted in `resyncs`, the sequence restarts from it), not a duplicate.
class CounterTracker {
 public:
  explicit CounterTracker(unsigned bits = 4);
  void add(unsigned value, bool after_gap = false);
  std::uint64_t received = 0, lost = 0, duplicates = 0, out_of_order = 0, resyncs = 0;

 private:
  unsigned modulus_, window_;
  bool started_ = false;
  std::int64_t last_seq_ = 0;
  std::vector<std::uint8_t> seen_;
};

struct GapRecord {
  std::int64_t period_ns = 0;
  std::uint64_t line = 0;
  std::int64_t timestamp_ns = 0;
};

class Analyzer {
 public:
  explicit Analyzer(AnalyzerConfig cfg);
  ~Analyzer();
  Analyzer(const Analyzer&) = delete;
  Analyzer& operator=(const Analyzer&) = delete;

  // One input line (1-based line number); parses, counts, and feeds frames. Returns the frame
  // if the line held one (for --decode), nullptr otherwise.
  const Frame* add_line(std::string_view line, std::uint64_t line_no);
  void add_frame(const Frame& f, std::uint64_t line_no);

  // Every figure, see tools/timing/README.md for the schema.
  [[nodiscard]] nlohmann::json report() const;
  [[nodiscard]] const AnalyzerConfig& config() const { return cfg_; }

 private:
  struct IdState;
  struct Pairing;
  IdState& state_for(const Frame& f);

  AnalyzerConfig cfg_;
  Frame scratch_;
  std::uint64_t lines_ = 0, blank_ = 0, malformed_ = 0, frames_ = 0, error_frames_ = 0;
  std::uint64_t remote_frames_ = 0, fd_frames_ = 0, extended_frames_ = 0, filtered_ = 0;
  std::int64_t first_ns_ = 0, last_ns_ = 0, prev_ns_ = 0;
  std::uint64_t inversions_ = 0;
  std::int64_t max_step_back_ns_ = 0;  // largest step back of a timestamp
  std::uint64_t max_step_back_line_ = 0;
  std::uint64_t fd_brs_frames_ = 0, first_fd_brs_line_ = 0;
  std::uint32_t first_fd_brs_key_ = 0;
  std::vector<BusiestWindow> windows_;
  std::vector<std::pair<std::uint64_t, std::string>> malformed_list_;
  std::vector<std::string> warnings_;
  std::unordered_map<std::uint32_t, std::unique_ptr<IdState>> ids_;
  std::uint32_t last_key_ = 0xFFFFFFFFu;
  IdState* last_state_ = nullptr;
  std::unique_ptr<Pairing> pairing_;
};

// "0x101" for standard IDs, "0x18ff0001" (8 digits) for extended ones.
std::string id_string(std::uint32_t key);
// Accepts "0x101", "101" (hex), optionally with an 'x' suffix for extended ("18FF0001x") or
// more than 3 digits -> extended. Throws std::invalid_argument.
std::uint32_t parse_id_key(std::string_view s);
// "500k", "1M", "250000", "2.5M" -> bit/s. Throws std::invalid_argument.
double parse_bitrate(std::string_view s);

// cantools-style decoding of a frame: "<line> ::\nNAME(\n    Sig: value unit,\n...)".
std::string decode_frame(std::string_view line, const Frame& f, const Message& m);

// Human-readable table of a report.
std::string format_table(const nlohmann::json& report);

}  // namespace imptrack::timing
