#include "imptrack/timing/analyzer.hpp"

#include "imptrack/timing/log_mode.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace imptrack::timing {

// ---------------------------------------------------------------------------------------------
unsigned CounterSpec::value(const Frame& f) const {
  Signal s;
  s.start_bit = start_bit;
  s.length = length;
  s.order = order;
  return static_cast<unsigned>(s.raw_unsigned(std::span<const std::uint8_t>(f.data.data(), f.len)));
}

CounterSpec CounterSpec::from_signal(const Signal& s) {
  return CounterSpec{s.name, s.start_bit, s.length, s.order};
}

// ---------------------------------------------------------------------------------------------
CounterTracker::CounterTracker(unsigned bits)
    : modulus_(1u << bits), window_(std::max(1u, (1u << bits) / 2)), seen_(window_, 0) {}

void CounterTracker::add(unsigned value, bool after_gap) {
  value &= modulus_ - 1;
  ++received;
  auto slot = [&](std::int64_t seq) -> std::uint8_t& {
    return seen_[static_cast<std::size_t>(((seq % window_) + window_) % window_)];
  };
  if (!started_) {
    started_ = true;
    last_seq_ = value;
    slot(last_seq_) = 1;
    return;
  }
  const unsigned last = static_cast<unsigned>(last_seq_ % modulus_);
  const unsigned d = (value - last) & (modulus_ - 1);
  if (after_gap && (d == 0 || d > modulus_ / 2)) {
    ++resyncs;
    std::fill(seen_.begin(), seen_.end(), std::uint8_t{0});
    last_seq_ += modulus_ + d;  // any sequence number congruent to value, ahead of the old ones
    slot(last_seq_) = 1;
    return;
  }
  if (d == 0) {
    ++duplicates;
    return;
  }
  if (d <= modulus_ / 2 || modulus_ == 2) {  // forward jump: d-1 values skipped
    for (unsigned k = 1; k < d; ++k) slot(last_seq_ + k) = 0;
    lost += d - 1;
    last_seq_ += d;
    slot(last_seq_) = 1;
    return;
  }
  const std::int64_t seq =
      last_seq_ - static_cast<std::int64_t>(modulus_ - d);  // behind the newest
  std::uint8_t& s = slot(seq);
  if (s) {
    ++duplicates;
  } else {
    s = 1;
    ++out_of_order;
    if (lost) --lost;
  }
}

// ---------------------------------------------------------------------------------------------
struct Analyzer::IdState {
  std::uint32_t key = 0;
  std::string name;
  std::uint64_t count = 0, remote = 0, reversals = 0;
  std::int64_t first_ns = 0, last_ns = 0;
  LogHistogram period;
  RunningStats period_stats;       // ns
  std::vector<GapRecord> largest;  // the largest periods, descending, at most max_listed
  double bus_time_exact_s = 0.0, bus_time_worst_s = 0.0;
  std::uint64_t bits_exact = 0, bits_worst = 0, stuff_exact = 0;
  std::uint8_t min_len = 255, max_len = 0;
  bool fd = false;
  std::optional<CounterSpec> counter;
  CounterTracker tracker{4};
  std::uint64_t counter_short = 0;  // frames too short to hold the counter
};

struct Analyzer::Pairing {
  CounterSpec sensor, command;
  unsigned modulus = 16;
  struct Slot {
    std::int64_t ts = 0;
    std::uint64_t index = 0;
    bool valid = false, answered = false;
  };
  std::vector<Slot> slots;
  struct Pending {
    std::int64_t ts = 0;
    std::uint64_t sensors_at = 0;
    bool valid = false;
  };
  std::vector<Pending> pending;  // commands waiting for their sensor frame, per counter value
  std::uint64_t sensors = 0, commands = 0, unpaired = 0, repeated = 0, overwritten = 0,
                log_order_pairs = 0;
  std::uint64_t deadline_misses = 0, negative = 0, too_short = 0;
  LogHistogram hist;
  RunningStats stats;  // ns
  std::vector<GapRecord> worst;
};

namespace {

void keep_largest(std::vector<GapRecord>& v, const GapRecord& r, std::size_t max) {
  if (max == 0) return;
  if (v.size() == max && v.back().period_ns >= r.period_ns) return;
  auto it = std::upper_bound(v.begin(), v.end(), r, [](const GapRecord& a, const GapRecord& b) {
    return a.period_ns > b.period_ns;
  });
  v.insert(it, r);
  if (v.size() > max) v.pop_back();
}

double us(double ns) { return ns / 1000.0; }
double ts_s(std::int64_t ns) { return static_cast<double>(ns) / 1e9; }

}  // namespace

// ---------------------------------------------------------------------------------------------
BusiestWindow::BusiestWindow(double window_s)
    : window_s_(window_s), window_ns_(static_cast<std::int64_t>(std::llround(window_s * 1e9))) {}

void BusiestWindow::add(std::int64_t ts_ns, std::int64_t exact_ps, std::int64_t worst_ps,
                        std::uint64_t line) {
  q_.push_back({ts_ns, exact_ps, worst_ps});
  sum_exact_ += exact_ps;
  sum_worst_ += worst_ps;
  // Frames that ended at or before ts - W are outside (t - W, t]. A timestamp that went backwards
  // stays until the newer ones in front of it leave (bounded: the window slides on).
  while (!q_.empty() && q_.front().ts <= ts_ns - window_ns_) {
    sum_exact_ -= q_.front().exact;
    sum_worst_ -= q_.front().worst;
    q_.pop_front();
  }
  if (sum_exact_ > max_exact_) {
    max_exact_ = sum_exact_;
    max_end_ns_ = ts_ns;
    max_frames_ = q_.size();
    max_line_ = line;
  }
  max_worst_ = std::max(max_worst_, sum_worst_);
}

nlohmann::json BusiestWindow::report(std::int64_t first_ns, std::int64_t last_ns) const {
  const double w_ps = static_cast<double>(window_ns_) * 1e3;
  return {{"window_s", window_s_},
          {"percent", 100.0 * static_cast<double>(max_exact_) / w_ps},
          {"percent_worst_case", 100.0 * static_cast<double>(max_worst_) / w_ps},
          {"start_timestamp", static_cast<double>(max_end_ns_ - window_ns_) / 1e9},
          {"end_timestamp", static_cast<double>(max_end_ns_) / 1e9},
          {"end_line", max_line_},
          {"frames", max_frames_},
          {"log_shorter_than_window", last_ns - first_ns < window_ns_}};
}

// ---------------------------------------------------------------------------------------------
Analyzer::Analyzer(AnalyzerConfig cfg)
    : cfg_(std::move(cfg)), pairing_(std::make_unique<Pairing>()) {
  for (double w : cfg_.load_windows_s) windows_.emplace_back(w);
  auto& p = *pairing_;
  p.sensor = cfg_.default_alive;
  p.command = cfg_.default_echo;
  if (cfg_.dbc) {
    const Message* sm = cfg_.dbc->find(cfg_.sensor_key);
    const Message* cm = cfg_.dbc->find(cfg_.command_key);
    const Signal* ss = sm ? sm->find_signal(cfg_.alive_counter_signal) : nullptr;
    const Signal* cs = cm ? cm->find_signal(cfg_.command_counter_signal) : nullptr;
    if (ss) p.sensor = CounterSpec::from_signal(*ss);
    else
      warnings_.push_back(fmt::format("DBC has no signal {} in sensor frame {}; using bits {}|{}",
                                      cfg_.alive_counter_signal, id_string(cfg_.sensor_key),
                                      p.sensor.start_bit, p.sensor.length));
    if (cs) p.command = CounterSpec::from_signal(*cs);
    else
      warnings_.push_back(fmt::format("DBC has no signal {} in command frame {}; using bits {}|{}",
                                      cfg_.command_counter_signal, id_string(cfg_.command_key),
                                      p.command.start_bit, p.command.length));
  }
  unsigned bits = std::min(p.sensor.length, 16u);
  if (p.sensor.length > 16)
    warnings_.push_back("sensor counter longer than 16 bits: only the low 16 bits are paired");
  if (p.command.length != p.sensor.length)
    warnings_.push_back(fmt::format("sensor counter is {} bits, command echo is {} bits",
                                    p.sensor.length, p.command.length));
  p.modulus = 1u << bits;
  p.slots.resize(p.modulus);
  p.pending.resize(p.modulus);
}

Analyzer::~Analyzer() = default;

Analyzer::IdState& Analyzer::state_for(const Frame& f) {
  const std::uint32_t key = f.key();
  if (key == last_key_ && last_state_) return *last_state_;
  auto& ptr = ids_[key];
  if (!ptr) {
    ptr = std::make_unique<IdState>();
    ptr->key = key;
    const Message* m = cfg_.dbc ? cfg_.dbc->find(key) : nullptr;
    if (m) ptr->name = m->name;
    if (cfg_.dbc) {
      if (const Signal* s = m ? m->find_signal(cfg_.alive_counter_signal) : nullptr)
        ptr->counter = CounterSpec::from_signal(*s);
    } else {
      ptr->counter = cfg_.default_alive;
    }
    if (ptr->counter) {
      if (ptr->counter->length > 16) ptr->counter.reset();
      else ptr->tracker = CounterTracker(ptr->counter->length);
    }
  }
  last_key_ = key;
  last_state_ = ptr.get();
  return *ptr;
}

const Frame* Analyzer::add_line(std::string_view line, std::uint64_t line_no) {
  ++lines_;
  LineResult r = parse_candump_line(line, scratch_);
  if (r.kind == LineKind::blank) {
    ++blank_;
    return nullptr;
  }
  if (r.kind == LineKind::malformed) {
    ++malformed_;
    if (malformed_list_.size() < cfg_.max_listed) malformed_list_.emplace_back(line_no, r.reason);
    return nullptr;
  }
  add_frame(scratch_, line_no);
  return &scratch_;
}

void Analyzer::add_frame(const Frame& f, std::uint64_t line_no) {
  if (!cfg_.interface.empty() && f.interface != cfg_.interface) {
    ++filtered_;
    return;
  }
  if (frames_ == 0 && error_frames_ == 0) first_ns_ = last_ns_ = prev_ns_ = f.timestamp_ns;
  if (f.timestamp_ns < prev_ns_) {  // logged after a frame stamped later
    ++inversions_;
    if (prev_ns_ - f.timestamp_ns > max_step_back_ns_) {
      max_step_back_ns_ = prev_ns_ - f.timestamp_ns;
      max_step_back_line_ = line_no;
    }
  }
  prev_ns_ = f.timestamp_ns;
  first_ns_ = std::min(first_ns_, f.timestamp_ns);
  last_ns_ = std::max(last_ns_, f.timestamp_ns);
  if (f.error) {
    ++error_frames_;
    return;
  }
  ++frames_;
  if (f.remote) ++remote_frames_;
  if (f.fd) ++fd_frames_;
  if (f.extended) ++extended_frames_;

  IdState& s = state_for(f);
  bool long_gap = false;
  if (s.count == 0) {
    s.first_ns = f.timestamp_ns;
  } else {
    const std::int64_t p = f.timestamp_ns - s.last_ns;
    if (s.counter && s.period_stats.count() >= 2)
      long_gap = static_cast<double>(p) >
                 static_cast<double>(1u << (s.counter->length - 1)) * s.period_stats.mean();
    if (p < 0) {
      ++s.reversals;
    } else {
      s.period.add(p);
      s.period_stats.add(static_cast<double>(p));
      keep_largest(s.largest, GapRecord{p, line_no, f.timestamp_ns}, cfg_.max_listed);
    }
  }
  ++s.count;
  s.last_ns = std::max(s.last_ns, f.timestamp_ns);
  if (s.count == 1) s.last_ns = f.timestamp_ns;
  s.min_len = std::min(s.min_len, f.len);
  s.max_len = std::max(s.max_len, f.len);
  s.fd = s.fd || f.fd;
  if (f.remote) ++s.remote;

  const FrameBits exact = exact_frame_bits(f);
  const FrameBits worst = worst_frame_bits(f);
  s.bits_exact += exact.total();
  s.bits_worst += worst.total();
  s.stuff_exact += exact.stuff;
  const double t_exact = frame_time_s(exact, f, cfg_.bus),
               t_worst = frame_time_s(worst, f, cfg_.bus);
  s.bus_time_exact_s += t_exact;
  s.bus_time_worst_s += t_worst;
  for (auto& w : windows_)
    w.add(f.timestamp_ns, std::llround(t_exact * 1e12), std::llround(t_worst * 1e12), line_no);
  if (f.fd && (f.fd_flags & kCanFdBrs) && fd_brs_frames_++ == 0) {
    first_fd_brs_line_ = line_no;
    first_fd_brs_key_ = f.key();
  }

  if (f.remote) return;
  if (s.counter) {
    Signal probe;
    probe.start_bit = s.counter->start_bit;
    probe.length = s.counter->length;
    probe.order = s.counter->order;
    if (probe.fits(f.len)) s.tracker.add(s.counter->value(f), long_gap);
    else ++s.counter_short;
  }

  auto& p = *pairing_;
  const std::uint32_t key = f.key();
  auto holds = [&](const CounterSpec& c) {
    Signal probe;
    probe.start_bit = c.start_bit;
    probe.length = c.length;
    probe.order = c.order;
    return probe.fits(f.len);
  };
  if ((key == cfg_.sensor_key && !holds(p.sensor)) ||
      (key == cfg_.command_key && !holds(p.command))) {
    ++p.too_short;
    return;
  }
  const std::uint64_t window = std::max(1u, p.modulus / 2);
  auto record = [&](std::int64_t lat, std::int64_t ts) {
    if (lat < 0) {
      ++p.negative;
      lat = 0;
    }
    p.hist.add(lat);
    p.stats.add(static_cast<double>(lat));
    keep_largest(p.worst, GapRecord{lat, line_no, ts}, cfg_.max_listed);
    if (cfg_.budget_us && static_cast<double>(lat) > *cfg_.budget_us * 1000.0) ++p.deadline_misses;
  };
  if (key == cfg_.sensor_key) {
    ++p.sensors;
    const unsigned c = p.sensor.value(f) & (p.modulus - 1);
    auto& slot = p.slots[c];
    // An unanswered sensor frame from an earlier counter wrap is overwritten: count it. A repeat
    // within the same wrap (a duplicate) inherits the slot instead.
    const bool same_wrap = slot.valid && p.sensors - slot.index < window;
    if (slot.valid && !slot.answered && !same_wrap) ++p.overwritten;
    slot = {f.timestamp_ns, p.sensors, true, same_wrap && slot.answered};
    // A COMMAND logged before its SENSOR (candump can write frames slightly out of timestamp
    // order): pair it now if the sensor's timestamp is not later than the command's.
    auto& pend = p.pending[c];
    if (pend.valid) {
      pend.valid = false;
      if (p.sensors - pend.sensors_at <= window && f.timestamp_ns <= pend.ts) {
        slot.answered = true;
        ++p.log_order_pairs;
        record(pend.ts - f.timestamp_ns, pend.ts);
      } else {
        ++p.unpaired;
      }
    }
  } else if (key == cfg_.command_key) {
    ++p.commands;
    const unsigned c = p.command.value(f) & (p.modulus - 1);
    auto& slot = p.slots[c];
    if (slot.valid && p.sensors - slot.index < window && f.timestamp_ns >= slot.ts) {
      if (slot.answered) {
        ++p.repeated;
      } else {
        slot.answered = true;
        record(f.timestamp_ns - slot.ts, f.timestamp_ns);
      }
    } else {
      // No matching SENSOR yet (or only one more than half a counter wrap old, or one with a
      // later timestamp): wait for it, in case the log has the two frames swapped.
      auto& pend = p.pending[c];
      if (pend.valid) ++p.unpaired;
      pend = {f.timestamp_ns, p.sensors, true};
    }
  }
}

nlohmann::json Analyzer::report() const {
  using nlohmann::json;
  json r;
  r["tool"] = "imptrack-timing";
  r["schema_version"] = 1;
  r["lines"] = lines_;
  r["frames"] = frames_;
  r["malformed_lines"] = malformed_;
  json ml = json::array();
  for (const auto& [line, reason] : malformed_list_)
    ml.push_back({{"line", line}, {"reason", reason}});
  r["malformed"] = ml;
  r["blank_lines"] = blank_;
  r["error_frames"] = error_frames_;
  r["remote_frames"] = remote_frames_;
  r["fd_frames"] = fd_frames_;
  r["extended_frames"] = extended_frames_;
  r["filtered_frames"] = filtered_;
  r["first_timestamp"] = ts_s(first_ns_);
  r["last_timestamp"] = ts_s(last_ns_);
  const double duration_s = ts_s(last_ns_ - first_ns_);
  r["duration_s"] = duration_s;
  r["percentile_method"] =
      "log-linear histogram: exact below 2048 ns, else 1024 buckets per power of two; "
      "nearest-rank, reported as the mean of the samples in the bucket: error < max(1 ns, "
      "value/1024), "
      "exact when the bucket holds one distinct value (always for microsecond timestamps below "
      "1.048 ms)";

  std::vector<const IdState*> sorted;
  for (const auto& [k, v] : ids_) sorted.push_back(v.get());
  std::sort(sorted.begin(), sorted.end(), [](auto* a, auto* b) { return a->key < b->key; });

  json ids = json::object();
  json hist_period = json::object();
  std::uint64_t lost = 0, dups = 0, ooo = 0;
  double total_exact = 0.0, total_worst = 0.0;
  json per_id = json::object(), per_id_worst = json::object(), frame_bits = json::object();
  std::map<std::uint32_t, double> rates;
  for (const IdState* s : sorted) {
    const std::string key = id_string(s->key);
    json j;
    if (!s->name.empty()) j["name"] = s->name;
    j["count"] = s->count;
    j["remote"] = s->remote;
    j["fd"] = s->fd;
    j["length"] = {{"min", s->min_len}, {"max", s->max_len}};
    const double span_s = ts_s(s->last_ns - s->first_ns);
    const double rate = (s->count >= 2 && span_s > 0) ? static_cast<double>(s->count - 1) / span_s
                        : duration_s > 0              ? static_cast<double>(s->count) / duration_s
                                                      : 0.0;
    rates[s->key] = rate;
    j["rate_hz"] = rate;
    const auto& h = s->period;
    json pj;
    pj["count"] = h.count();
    pj["mean"] = us(s->period_stats.mean());
    pj["min"] = us(s->period_stats.min());
    pj["max"] = us(s->period_stats.max());
    pj["std"] = us(s->period_stats.stddev());
    pj["p50"] = us(h.quantile(0.50));
    pj["p99"] = us(h.quantile(0.99));
    pj["p999"] = us(h.quantile(0.999));
    j["period_us"] = pj;
    j["timestamp_reversals"] = s->reversals;

    // Nominal period: given, or the median period.
    double nominal_ns = 0.0;
    std::string source = "none";
    if (auto it = cfg_.nominal_period_us.find(s->key); it != cfg_.nominal_period_us.end()) {
      nominal_ns = it->second * 1000.0;
      source = "given";
    } else if (h.count() > 0) {
      // The mean of the regular periods (within 0.5..1.5 x the median): robust to gaps and
      // duplicates like the median, but not biased by asymmetric jitter patterns.
      const double med = h.quantile(0.5);
      double sum = 0.0;
      std::uint64_t n = 0;
      h.for_each([&](std::int64_t, std::int64_t, std::uint64_t c, double v) {
        if (v > 0.5 * med && v <= 1.5 * med) {
          sum += v * static_cast<double>(c);
          n += c;
        }
      });
      nominal_ns = n ? sum / static_cast<double>(n) : med;
      source = "inferred";
    }
    std::uint64_t gaps = 0, missed = 0;
    json jit;
    jit["nominal_period_us"] = us(nominal_ns);
    jit["nominal_source"] = source;
    if (nominal_ns > 0 && h.count() > 0) {
      const double limit = 1.5 * nominal_ns;
      double sum = 0, sum2 = 0, max_abs = 0;
      std::uint64_t n = 0;
      std::vector<std::pair<double, std::uint64_t>> devs;
      h.for_each([&](std::int64_t, std::int64_t, std::uint64_t c, double v) {
        v = std::clamp(v, static_cast<double>(h.min()), static_cast<double>(h.max()));
        if (v > limit) {
          gaps += c;
          const double cycles = std::round(v / nominal_ns);
          missed += c * static_cast<std::uint64_t>(std::max(1.0, cycles - 1.0));
          return;
        }
        const double d = v - nominal_ns;
        sum += d * static_cast<double>(c);
        sum2 += d * d * static_cast<double>(c);
        max_abs = std::max(max_abs, std::abs(d));
        n += c;
        devs.emplace_back(std::abs(d), c);
      });
      std::sort(devs.begin(), devs.end());
      auto dev_q = [&](double q) {
        if (n == 0) return 0.0;
        auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(n)));
        rank = std::max<std::uint64_t>(rank, 1);
        std::uint64_t seen = 0;
        for (auto& [d, c] : devs) {
          seen += c;
          if (seen >= rank) return d;
        }
        return devs.empty() ? 0.0 : devs.back().first;
      };
      jit["samples"] = n;
      jit["mean"] = n ? us(sum / static_cast<double>(n)) : 0.0;
      jit["rms"] = n ? us(std::sqrt(sum2 / static_cast<double>(n))) : 0.0;
      jit["max_abs"] = us(max_abs);
      jit["p99_abs"] = us(dev_q(0.99));
      jit["p999_abs"] = us(dev_q(0.999));
    }
    jit["note"] =
        "deviation of each period from the nominal, over periods <= 1.5 nominal (gaps excluded)";
    j["jitter_us"] = jit;
    j["gaps"] = gaps;
    j["missed_cycles"] = missed;
    json lg = json::array();
    for (const auto& g : s->largest) {
      if (nominal_ns > 0 && static_cast<double>(g.period_ns) > 1.5 * nominal_ns)
        lg.push_back({{"line", g.line},
                      {"timestamp", ts_s(g.timestamp_ns)},
                      {"period_us", us(static_cast<double>(g.period_ns))}});
    }
    j["gap_list"] = lg;
    if (s->counter) {
      j["counter"] = {
          {"signal", s->counter->name},          {"start_bit", s->counter->start_bit},
          {"length", s->counter->length},        {"lost", s->tracker.lost},
          {"duplicates", s->tracker.duplicates}, {"out_of_order", s->tracker.out_of_order},
          {"resyncs", s->tracker.resyncs},       {"frames_too_short", s->counter_short}};
      lost += s->tracker.lost;
      dups += s->tracker.duplicates;
      ooo += s->tracker.out_of_order;
    } else {
      j["counter"] = nullptr;
    }
    // Bus load: rate x mean frame time.
    const double n = static_cast<double>(std::max<std::uint64_t>(s->count, 1));
    const double u_exact = rate * s->bus_time_exact_s / n;
    const double u_worst = rate * s->bus_time_worst_s / n;
    total_exact += u_exact;
    total_worst += u_worst;
    per_id[key] = 100.0 * u_exact;
    per_id_worst[key] = 100.0 * u_worst;
    frame_bits[key] = {{"mean_exact", static_cast<double>(s->bits_exact) / n},
                       {"mean_stuff_bits", static_cast<double>(s->stuff_exact) / n},
                       {"worst_case", static_cast<double>(s->bits_worst) / n},
                       {"mean_time_us", 1e6 * s->bus_time_exact_s / n},
                       {"worst_case_time_us", 1e6 * s->bus_time_worst_s / n}};
    j["bus_load_percent"] = 100.0 * u_exact;
    ids[key] = j;

    json hb = json::array();
    h.for_each([&](std::int64_t lo, std::int64_t w, std::uint64_t c, double) {
      hb.push_back({us(static_cast<double>(lo)), us(static_cast<double>(w)), c});
    });
    hist_period[key] = hb;
  }
  r["ids"] = ids;

  const auto& p = *pairing_;
  json lat;
  lat["sensor_id"] = id_string(cfg_.sensor_key);
  lat["command_id"] = id_string(cfg_.command_key);
  lat["sensor_counter"] = {
      {"signal", p.sensor.name}, {"start_bit", p.sensor.start_bit}, {"length", p.sensor.length}};
  lat["command_counter"] = {
      {"signal", p.command.name}, {"start_bit", p.command.start_bit}, {"length", p.command.length}};
  lat["count"] = p.hist.count();
  lat["mean"] = us(p.stats.mean());
  lat["min"] = us(p.stats.min());
  lat["max"] = us(p.stats.max());
  lat["std"] = us(p.stats.stddev());
  lat["p50"] = us(p.hist.quantile(0.5));
  lat["p99"] = us(p.hist.quantile(0.99));
  lat["p999"] = us(p.hist.quantile(0.999));
  std::uint64_t unanswered = p.overwritten;
  for (const auto& sl : p.slots)
    if (sl.valid && !sl.answered) ++unanswered;
  lat["sensor_frames"] = p.sensors;
  lat["command_frames"] = p.commands;
  std::uint64_t unpaired = p.unpaired;
  for (const auto& pe : p.pending)
    if (pe.valid) ++unpaired;
  lat["unpaired_commands"] = unpaired;
  lat["paired_out_of_log_order"] = p.log_order_pairs;
  lat["repeated_commands"] = p.repeated;
  lat["unanswered_sensors"] = unanswered;
  lat["negative_clamped"] = p.negative;
  lat["frames_too_short"] = p.too_short;
  lat["budget_us"] = cfg_.budget_us ? json(*cfg_.budget_us) : json(nullptr);
  json worst = json::array();
  for (const auto& g : p.worst)
    worst.push_back({{"line", g.line},
                     {"timestamp", ts_s(g.timestamp_ns)},
                     {"latency_us", us(static_cast<double>(g.period_ns))}});
  lat["worst"] = worst;
  r["latency_us"] = lat;
  r["deadline_misses"] = p.deadline_misses;
  r["unpaired_commands"] = unpaired;
  r["timestamp_inversions"] = inversions_;
  r["timestamp_max_step_back_us"] = us(static_cast<double>(max_step_back_ns_));
  r["timestamp_max_step_back_line"] = max_step_back_line_;
  r["unanswered_sensors"] = unanswered;
  r["lost"] = lost;
  r["duplicates"] = dups;
  r["out_of_order"] = ooo;

  json bl;
  bl["bitrate"] = cfg_.bus.bitrate;
  bl["data_bitrate"] = cfg_.bus.data_rate();
  bl["total_percent"] = 100.0 * total_exact;
  bl["total_percent_worst_case"] = 100.0 * total_worst;
  bl["per_id_percent"] = per_id;
  bl["per_id_percent_worst_case"] = per_id_worst;
  bl["frame_bits"] = frame_bits;
  bl["headroom_percent"] = 100.0 * cfg_.headroom;
  double control_rate = 0.0;
  std::string control_source = "sensor_id";
  if (auto it = rates.find(cfg_.sensor_key); it != rates.end() && it->second > 0) {
    control_rate = it->second;
  } else {
    control_source = "fastest_id";
    for (auto& [k, v] : rates) control_rate = std::max(control_rate, v);
  }
  bl["control_rate_hz"] = control_rate;
  bl["control_rate_source"] = control_source;
  bl["max_control_rate_hz"] = total_worst > 0 ? control_rate * cfg_.headroom / total_worst : 0.0;
  bl["max_control_rate_hz_actual_stuffing"] =
      total_exact > 0 ? control_rate * cfg_.headroom / total_exact : 0.0;
  bl["fd_brs_frames"] = fd_brs_frames_;
  json bw = json::array();
  for (const auto& w : windows_) bw.push_back(w.report(first_ns_, last_ns_));
  bl["busiest_window"] = bw;
  bl["method"] =
      "per ID: rate x mean frame time (exact stuffing / worst case, 3-bit IFS included); max "
      "control rate: all rates "
      "scaled with the control rate until worst-case load reaches the headroom";
  r["bus_load"] = bl;

  json hl = json::array();
  p.hist.for_each([&](std::int64_t lo, std::int64_t w, std::uint64_t c, double) {
    hl.push_back({us(static_cast<double>(lo)), us(static_cast<double>(w)), c});
  });
  r["histograms"] = {{"format", "[lower_us, width_us, count] per non-empty bucket"},
                     {"period_us", hist_period},
                     {"latency_us", hl}};
  std::vector<std::string> warnings = warnings_;
  if (inversions_ > 0)
    warnings.push_back(
        fmt::format("timestamps go backwards {} time(s), by up to {:.1f} us (line {}): candump "
                    "wrote frames out of "
                    "timestamp order; a period across a step back is not used",
                    inversions_, us(static_cast<double>(max_step_back_ns_)), max_step_back_line_));
  if (fd_brs_frames_ > 0 && cfg_.bus.data_bitrate <= 0.0)
    warnings.push_back(
        fmt::format("{} CAN FD frame(s) with BRS (first: line {}, ID {}) but no --data-bitrate: "
                    "their data phase is "
                    "timed at the nominal bit rate, as if the bus were not switching",
                    fd_brs_frames_, first_fd_brs_line_, id_string(first_fd_brs_key_)));
  r["warnings"] = warnings;
  return r;
}

// ---------------------------------------------------------------------------------------------
std::string id_string(std::uint32_t key) {
  if (key & kCanEffFlag) return fmt::format("0x{:08x}", key & kCanEffMask);
  return fmt::format("0x{:x}", key);
}

std::uint32_t parse_id_key(std::string_view s) {
  bool ext = false;
  if (!s.empty() && (s.back() == 'x' || s.back() == 'X') && !(s.size() == 2 && s[0] == '0')) {
    ext = true;
    s.remove_suffix(1);
  }
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) s.remove_prefix(2);
  if (s.empty() || s.size() > 8) throw std::invalid_argument("bad CAN ID");
  std::uint32_t v = 0;
  for (char c : s) {
    int h = (c >= '0' && c <= '9')   ? c - '0'
            : (c >= 'a' && c <= 'f') ? c - 'a' + 10
            : (c >= 'A' && c <= 'F') ? c - 'A' + 10
                                     : -1;
    if (h < 0) throw std::invalid_argument("bad CAN ID (hexadecimal expected)");
    v = (v << 4) | static_cast<std::uint32_t>(h);
  }
  if (s.size() > 3 || v > kCanSffMask) ext = true;
  if (v > kCanEffMask) throw std::invalid_argument("CAN ID above 29 bits");
  return v | (ext ? kCanEffFlag : 0u);
}

double parse_bitrate(std::string_view s) {
  if (s.empty()) throw std::invalid_argument("empty bit rate");
  double mult = 1.0;
  char last = s.back();
  if (last == 'k' || last == 'K') mult = 1e3;
  else if (last == 'm' || last == 'M') mult = 1e6;
  if (mult != 1.0) s.remove_suffix(1);
  std::string str(s);
  std::size_t used = 0;
  double v = std::stod(str, &used);
  if (used != str.size() || !(v > 0)) throw std::invalid_argument("bad bit rate");
  return v * mult;
}

// ---------------------------------------------------------------------------------------------
namespace {
std::string py_float(double v) {
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}
}  // namespace

std::string decode_frame(std::string_view line, const Frame& f, const Message& m) {
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  std::string out = fmt::format("{} ::\n", line);
  const std::span<const std::uint8_t> data(f.data.data(), f.len);
  std::optional<std::uint64_t> mux;
  for (const auto& s : m.signals)
    if (s.is_multiplexer && !s.mux_id) mux = s.raw_unsigned(data);
  std::vector<std::string> parts;
  for (const auto& s : m.signals) {
    if (s.mux_id && (!mux || *mux != *s.mux_id)) continue;
    if (!s.fits(f.len)) continue;
    std::string value;
    if (s.integral_scaling()) {
      const double v = s.physical(data);
      value = fmt::format("{}", static_cast<long long>(v));
    } else {
      value = py_float(s.physical(data));
    }
    parts.push_back(
        fmt::format("    {}: {}{}{}", s.name, value, s.unit.empty() ? "" : " ", s.unit));
  }
  out += m.name + "(\n";
  for (std::size_t i = 0; i < parts.size(); ++i)
    out += parts[i] + (i + 1 < parts.size() ? ",\n" : "\n");
  out += ")";
  return out;
}

std::string format_table(const nlohmann::json& r) {
  std::string o;
  o +=
      fmt::format("imptrack-timing: {} lines, {} frames, {} malformed, {} error frames, {:.3f} s\n",
                  r["lines"].get<std::uint64_t>(), r["frames"].get<std::uint64_t>(),
                  r["malformed_lines"].get<std::uint64_t>(), r["error_frames"].get<std::uint64_t>(),
                  r["duration_s"].get<double>());
  for (const auto& m : r["malformed"])
    o += fmt::format("  malformed line {}: {}\n", m["line"].get<std::uint64_t>(),
                     m["reason"].get<std::string>());
  // The mode says what the wall clock means (lockstep: the simulation's speed) and gives the
  // plant-time view; the wall-clock tables below are then labelled as such.
  const bool loop_time = !r.contains("mode") || wall_clock_is_loop_time(r["mode"]);
  if (r.contains("mode")) o += format_log_mode(r["mode"]);
  // Gaps against a wall-clock period mean nothing then: not listed (they stay in the JSON).
  o += loop_time ? "\nPeriod per ID (us)\n"
                 : "\nWall-clock period per ID (us): the simulation's speed, not the control "
                   "period (gaps not counted; the "
                   "rates and control rate below are the simulation's speed too)\n";
  o += fmt::format(
      "{:<12} {:<12} {:>9} {:>9} {:>10} {:>10} {:>10} {:>9} {:>10} {:>10} {:>10} {:>6} {:>8} {:>6} "
      "{:>6} {:>6}\n",
      "id", "name", "count", "rate Hz", "mean", "min", "max", "std", "p50", "p99", "p99.9", "gaps",
      "jit p99", "lost", "dup", "ooo");
  for (const auto& [key, j] : r["ids"].items()) {
    const auto& p = j["period_us"];
    const auto& c = j["counter"];
    auto cnt = [&](const char* f) {
      return c.is_null() ? std::string("-") : std::to_string(c[f].get<std::uint64_t>());
    };
    const auto& jit = j["jitter_us"];
    o += fmt::format(
        "{:<12} {:<12} {:>9} {:>9.2f} {:>10.2f} {:>10.2f} {:>10.2f} {:>9.2f} {:>10.2f} {:>10.2f} "
        "{:>10.2f} {:>6} {:>8.2f} {:>6} {:>6} {:>6}\n",
        key, j.value("name", std::string("")), j["count"].get<std::uint64_t>(),
        j["rate_hz"].get<double>(), p["mean"].get<double>(), p["min"].get<double>(),
        p["max"].get<double>(), p["std"].get<double>(), p["p50"].get<double>(),
        p["p99"].get<double>(), p["p999"].get<double>(),
        loop_time ? std::to_string(j["gaps"].get<std::uint64_t>()) : std::string("-"),
        jit.value("p99_abs", 0.0), cnt("lost"), cnt("duplicates"), cnt("out_of_order"));
  }
  const auto& l = r["latency_us"];
  o += fmt::format(
      "\nLatency {} -> {} (us): n={} mean={:.2f} min={:.2f} p50={:.2f} p99={:.2f} p99.9={:.2f} "
      "max={:.2f}\n",
      l["sensor_id"].get<std::string>(), l["command_id"].get<std::string>(),
      l["count"].get<std::uint64_t>(), l["mean"].get<double>(), l["min"].get<double>(),
      l["p50"].get<double>(), l["p99"].get<double>(), l["p999"].get<double>(),
      l["max"].get<double>());
  o += fmt::format(
      "  deadline misses: {}{}  unpaired commands: {}  unanswered sensors: {}\n",
      r["deadline_misses"].get<std::uint64_t>(),
      l["budget_us"].is_null() ? std::string(" (no --budget-us)")
                               : fmt::format(" (budget {} us)", l["budget_us"].get<double>()),
      r["unpaired_commands"].get<std::uint64_t>(), r["unanswered_sensors"].get<std::uint64_t>());
  o += fmt::format("  lost: {}  duplicates: {}  out of order: {}\n", r["lost"].get<std::uint64_t>(),
                   r["duplicates"].get<std::uint64_t>(), r["out_of_order"].get<std::uint64_t>());
  const auto& b = r["bus_load"];
  o += fmt::format(
      "\nBus load at {:.0f} bit/s (data {:.0f} bit/s): {:.2f} % (worst-case stuffing {:.2f} %)\n",
      b["bitrate"].get<double>(), b["data_bitrate"].get<double>(), b["total_percent"].get<double>(),
      b["total_percent_worst_case"].get<double>());
  for (const auto& [key, v] : b["per_id_percent"].items())
    o += fmt::format("  {:<12} {:>7.3f} %  (worst {:>7.3f} %, {:.1f} bits/frame, worst {:.0f})\n",
                     key, v.get<double>(), b["per_id_percent_worst_case"][key].get<double>(),
                     b["frame_bits"][key]["mean_exact"].get<double>(),
                     b["frame_bits"][key]["worst_case"].get<double>());
  o += fmt::format(
      "  control rate {:.2f} Hz; max control rate at {:.0f} % headroom: {:.1f} Hz (worst case), "
      "{:.1f} Hz (actual stuffing)\n",
      b["control_rate_hz"].get<double>(), b["headroom_percent"].get<double>(),
      b["max_control_rate_hz"].get<double>(),
      b["max_control_rate_hz_actual_stuffing"].get<double>());
  for (const auto& w : b["busiest_window"])
    o += fmt::format(
        "  busiest {} s window: {:.2f} % (worst-case stuffing {:.2f} %), {:.6f} .. {:.6f}, {} "
        "frames{}\n",
        w["window_s"].get<double>(), w["percent"].get<double>(),
        w["percent_worst_case"].get<double>(), w["start_timestamp"].get<double>(),
        w["end_timestamp"].get<double>(), w["frames"].get<std::uint64_t>(),
        w["log_shorter_than_window"].get<bool>() ? " (log shorter than the window)" : "");
  return o;
}

}  // namespace imptrack::timing
