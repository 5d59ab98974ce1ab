#include "rules.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <utility>

#include "imptrack/sil/runtime.hpp"

namespace imptrack::fault_proxy {

namespace proto = imptrack::protocol;

const char* dir_name(int dir) { return dir == kA2B ? "a2b" : "b2a"; }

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

// ---- rule specs -------------------------------------------------------------------------------

namespace {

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

ParsedRule refuse(std::string msg) { return {std::nullopt, std::move(msg)}; }

// The same words as sil::Checker::real, which exits; here the message is returned.
std::optional<std::string> real_error(const std::string& opt, double v, const sil::Range& r) {
  if (!std::isfinite(v) || v < r.lo || v > r.hi) {
    return opt + " must be a finite number in " + sil::range_text(r) + ", got " +
           sil::format_number(v);
  }
  return std::nullopt;
}

std::optional<std::string> to_double(const std::string& s, const std::string& what, double& v) {
  try {
    std::size_t used = 0;
    v = std::stod(s, &used);
    if (used == s.size()) return std::nullopt;
  } catch (const std::exception&) {
  }
  return what + ": not a number: '" + s + "'";
}

std::optional<std::string> parse_dir_id(const std::string& d, const std::string& i, Rule& r,
                                        const std::string& what) {
  if (d == "a2b") {
    r.dir = kA2B;
  } else if (d == "b2a") {
    r.dir = kB2A;
  } else if (d == "both") {
    r.dir = -1;
  } else {
    return what + ": direction must be a2b, b2a or both: '" + d + "'";
  }
  if (i == "*") {
    r.id = -1;
    return std::nullopt;
  }
  try {
    std::size_t used = 0;
    r.id = static_cast<std::int64_t>(std::stoul(i, &used, 0));
    if (used == i.size() && r.id <= 0x1FFFFFFF) return std::nullopt;
  } catch (const std::exception&) {
  }
  return what + ": bad ID '" + i + "'";
}

}  // namespace

ParsedRule parse_prob_rule(const std::string& spec, const char* what) {
  const std::string w = what;
  const auto f = split(spec, ':');
  if (f.size() != 3) return refuse(w + " wants DIR:ID:P, got '" + spec + "'");
  Rule r;
  if (auto e = parse_dir_id(f[0], f[1], r, w)) return refuse(*e);
  if (auto e = to_double(f[2], w, r.p)) return refuse(*e);
  if (auto e = real_error(w + " P", r.p, lim::kProbability)) return refuse(*e);
  return {r, {}};
}

ParsedRule parse_burst(const std::string& spec) {
  const auto f = split(spec, ':');
  if (f.size() != 4) return refuse("--burst wants DIR:ID:T:N, got '" + spec + "'");
  Rule r;
  if (auto e = parse_dir_id(f[0], f[1], r, "--burst")) return refuse(*e);
  if (auto e = to_double(f[2], "--burst T", r.t)) return refuse(*e);
  if (auto e = real_error("--burst T", r.t, lim::kPlantTime)) return refuse(*e);
  unsigned long long n = 0;
  if (!sil::parse_unsigned(f[3], n)) {
    return refuse("--burst N must be an integer in " + sil::range_text(lim::kBurstFrames) +
                  ", got '" + f[3] + "'");
  }
  if (static_cast<double>(n) < lim::kBurstFrames.lo ||
      static_cast<double>(n) > lim::kBurstFrames.hi) {
    return refuse("--burst N must be an integer in " + sil::range_text(lim::kBurstFrames) +
                  ", got " + std::to_string(std::min<unsigned long long>(n, LLONG_MAX)));
  }
  r.n = static_cast<long>(n);
  return {r, {}};
}

// ---- results ----------------------------------------------------------------------------------

nlohmann::json Counts::to_json() const {
  return {{"received", received},
          {"forwarded", forwarded},
          {"dropped_random", dropped_random},
          {"dropped_burst", dropped_burst},
          {"delayed", delayed},
          {"duplicated", duplicated},
          {"corrupted", corrupted},
          {"stuck", stuck},
          {"out_of_range", out_of_range},
          {"send_failures", send_failures}};
}

nlohmann::json Event::to_json() const {
  return nlohmann::json{{"kind", kind},
                        {"dir", dir < 0 ? "both" : dir_name(dir)},
                        {"id", id},
                        {"frames", frames},
                        {"first_step", first_step},
                        {"last_step", last_step},
                        {"first_rx_realtime_ns", first_rx_realtime_ns},
                        {"last_rx_realtime_ns", last_rx_realtime_ns}};
}

// ---- the engine -------------------------------------------------------------------------------

Engine::Engine(Config cfg)
    : cfg_(std::move(cfg)),
      flood_on_(cfg_.flood_factor > 0),
      flood_a_(flood_on_ && cfg_.flood_side != FloodSide::kB),
      flood_b_(flood_on_ && cfg_.flood_side != FloodSide::kA),
      jitter_ns_(static_cast<std::int64_t>(cfg_.jitter_us * 1e3)),
      dup_delay_ns_(static_cast<std::int64_t>(cfg_.dup_delay_us * 1e3)),
      // F x the frame rate on the wall clock: one round per 1 / (F x rate / time scale) s.
      flood_period_ns_(flood_on_
                           ? static_cast<std::int64_t>(
                                 1e9 * cfg_.time_scale / (cfg_.flood_factor * cfg_.rate_hz) + 0.5)
                           : 0),
      from_step_(static_cast<long>(cfg_.from_s * cfg_.rate_hz + 0.5)),
      until_step_(cfg_.until_s ? static_cast<long>(*cfg_.until_s * cfg_.rate_hz + 0.5) : LONG_MAX),
      burst_left_(cfg_.bursts.size(), -1),
      burst_events_(cfg_.bursts.size()) {}

void Engine::note(Event& e, std::int64_t rx_realtime_ns, long step) {
  if (e.frames == 0) {
    e.first_rx_realtime_ns = rx_realtime_ns;
    e.first_step = step;
  }
  e.last_rx_realtime_ns = rx_realtime_ns;
  e.last_step = step;
  ++e.frames;
}

void Engine::enqueue(int dir, const hal::CanFrame& f, bool corrupted, std::int64_t now_ns,
                     std::int64_t delay_ns, std::vector<Transmit>& out) {
  std::int64_t rel = now_ns + delay_ns;
  auto& lr = last_release_[dir][f.id];
  if (rel < lr) rel = lr;  // keep per-ID order
  // Bus-paced runs: the frame closing a cycle (SYNC towards the firmware, STATUS towards the
  // plant) never overtakes an earlier frame of its direction.
  const bool closes_cycle = (dir == kA2B && f.id == proto::SyncMsg::kId) ||
                            (dir == kB2A && f.id == proto::StatusMsg::kId);
  if (cfg_.pace_order && closes_cycle && rel < last_release_dir_[dir]) rel = last_release_dir_[dir];
  if (rel > last_release_dir_[dir]) last_release_dir_[dir] = rel;
  lr = rel;
  const Transmit t{dir == kA2B ? 1 : 0, dir, f, corrupted};
  if (rel <= now_ns && queue_.empty()) {
    out.push_back(t);
  } else {
    queue_.push({rel, seq_++, t});
  }
}

// One flood frame per flooded side: a random foreign ID (never the protocol's), DLC 0..8.
void Engine::flood_round(std::vector<Transmit>& out) {
  for (int side = 0; side < 2; ++side) {
    if ((side == 0 && !flood_a_) || (side == 1 && !flood_b_)) continue;
    const std::uint64_t r = draw(cfg_.seed, kFlood, side, 0, flood_index_);
    hal::CanFrame f;
    do {
      f.id = static_cast<std::uint32_t>(splitmix64(r + f.id) % 0x800u);
    } while (f.id == proto::ReferenceMsg::kId || f.id == proto::SensorMsg::kId ||
             f.id == proto::CommandMsg::kId || f.id == proto::StatusMsg::kId ||
             f.id == proto::SyncMsg::kId);
    f.len = static_cast<std::uint8_t>((r >> 16) % 9u);
    const std::uint64_t data = splitmix64(r ^ 0x5555);
    for (int i = 0; i < 8; ++i) f.data[i] = static_cast<std::uint8_t>(data >> (8 * i));
    out.push_back(Transmit{side, -1, f, false});
  }
  ++flood_index_;
}

void Engine::on_frame(int dir, hal::CanFrame f, std::int64_t rx_realtime_ns, std::int64_t now_ns,
                      std::vector<Transmit>& out) {
  if (first_frame_rt_ == 0) first_frame_rt_ = rx_realtime_ns;
  if (dir == kA2B && f.id == proto::SensorMsg::kId && !f.extended) {
    ++step_;
    // Plant-time flood (bus-paced runs): F frames per plant step inside the window.
    if (flood_on_ && cfg_.flood_plant_time && in_window()) {
      for (long i = 0; i < std::lround(cfg_.flood_factor); ++i) flood_round(out);
    }
  }
  auto& tc = total_[dir];
  auto& pc = per_id_[dir][f.id];
  ++tc.received;
  ++pc.received;
  const std::uint64_t idx = frame_index_[dir][f.id]++;
  const bool win = in_window();
  const std::uint64_t seed = cfg_.seed;

  // Bursts: by plant time, outside the window logic.
  for (std::size_t i = 0; i < cfg_.bursts.size(); ++i) {
    const Rule& b = cfg_.bursts[i];
    if (!b.matches(dir, f.id)) continue;
    if (burst_left_[i] < 0 && step_ >= static_cast<long>(b.t * cfg_.rate_hz + 0.5)) {
      burst_left_[i] = b.n;
      burst_events_[i] = Event{"burst", b.dir, static_cast<std::uint32_t>(b.id), step_};
    }
    if (burst_left_[i] > 0) {
      --burst_left_[i];
      note(burst_events_[i], rx_realtime_ns, step_);
      ++tc.dropped_burst;
      ++pc.dropped_burst;
      return;
    }
  }
  if (!win) {
    enqueue(dir, f, false, now_ns, 0, out);
    return;
  }
  bool touched = false;
  for (const Rule& r : cfg_.drops) {
    if (r.matches(dir, f.id) && u01(draw(seed, kDrop, dir, f.id, idx)) < r.p) {
      ++tc.dropped_random;
      ++pc.dropped_random;
      note(window_event_, rx_realtime_ns, step_);
      return;
    }
  }
  const bool range = cfg_.range_sensor_m.has_value();
  if (dir == kA2B && f.id == proto::SensorMsg::kId && (cfg_.stuck_sensor || range) && !f.extended) {
    proto::SensorMsg m;
    if (proto::decode(f.data.data(), f.len, m) == proto::DecodeError::kOk) {
      if (cfg_.stuck_sensor) {
        // A faulty sensor, not a bus fault: the first value of the window, re-encoded with the
        // frame's own (advancing) alive counter and a valid CRC.
        if (!have_stuck_) {
          stuck_value_ = m;
          have_stuck_ = true;
        }
        proto::SensorMsg s = stuck_value_;
        s.counter = m.counter;
        proto::Payload p{};
        proto::encode(s, p);
        f = sil::payload_frame(f.id, p);
        ++tc.stuck;
        ++pc.stuck;
        note(stuck_event_, rx_realtime_ns, step_);
      } else {
        m.position = proto::SensorMsg::kPosition.to_raw(*cfg_.range_sensor_m);
        proto::Payload p{};
        proto::encode(m, p);
        f = sil::payload_frame(f.id, p);
        ++tc.out_of_range;
        ++pc.out_of_range;
        note(range_event_, rx_realtime_ns, step_);
      }
      touched = true;
    }
  }
  bool corrupted = false;
  for (const Rule& r : cfg_.flips) {
    if (f.len > 0 && r.matches(dir, f.id) && u01(draw(seed, kFlip, dir, f.id, idx)) < r.p) {
      const auto bit = draw(seed, kFlipBit, dir, f.id, idx) % (8u * f.len);
      f.data[bit / 8] = static_cast<std::uint8_t>(f.data[bit / 8] ^ (1u << (bit % 8)));
      corrupted = true;
      touched = true;
      break;
    }
  }
  std::int64_t delay = 0;
  if (jitter_ns_ > 0) {
    delay = static_cast<std::int64_t>(u01(draw(seed, kJitter, dir, f.id, idx)) *
                                      static_cast<double>(jitter_ns_));
    ++tc.delayed;
    ++pc.delayed;
    touched = true;
  }
  enqueue(dir, f, corrupted, now_ns, delay, out);
  for (const Rule& r : cfg_.dups) {
    if (r.matches(dir, f.id) && u01(draw(seed, kDup, dir, f.id, idx)) < r.p) {
      ++tc.duplicated;
      ++pc.duplicated;
      enqueue(dir, f, corrupted, now_ns, delay + dup_delay_ns_,
              out);  // a corrupted copy counts again
      touched = true;
      break;
    }
  }
  if (touched) note(window_event_, rx_realtime_ns, step_);
}

void Engine::on_clock(std::int64_t now_ns, std::vector<Transmit>& out) {
  while (!queue_.empty() && queue_.top().release_ns <= now_ns) {
    out.push_back(queue_.top().t);
    queue_.pop();
  }
  // Wall-clock flood (real-time runs): F x the frame rate on the wall clock, inside the window.
  if (!flood_on_ || cfg_.flood_plant_time) return;
  if (!in_window()) {
    next_flood_ns_ = 0;
    return;
  }
  if (next_flood_ns_ == 0) next_flood_ns_ = now_ns;
  while (next_flood_ns_ <= now_ns) {
    flood_round(out);
    next_flood_ns_ += flood_period_ns_;
  }
}

void Engine::flush(std::vector<Transmit>& out) {
  while (!queue_.empty()) {
    out.push_back(queue_.top().t);
    queue_.pop();
  }
}

std::optional<std::int64_t> Engine::next_due_ns() const {
  std::optional<std::int64_t> due;
  if (!queue_.empty()) due = queue_.top().release_ns;
  if (next_flood_ns_ > 0) due = due ? std::min(*due, next_flood_ns_) : next_flood_ns_;
  return due;
}

void Engine::sent(const Transmit& t, bool ok) {
  if (t.dir < 0) {
    ++(ok ? flood_sent_ : flood_failed_)[t.port];
    return;
  }
  auto& tc = total_[t.dir];
  auto& pc = per_id_[t.dir][t.frame.id];
  if (ok) {
    ++tc.forwarded;
    ++pc.forwarded;
    if (t.corrupted) {  // counted only when its send succeeded
      ++tc.corrupted;
      ++pc.corrupted;
    }
  } else {
    ++tc.send_failures;
    ++pc.send_failures;
  }
}

std::vector<Event> Engine::events() const {
  std::vector<Event> evs;
  for (const auto& e : burst_events_) {
    if (e.frames > 0) evs.push_back(e);
  }
  for (const Event* e : {&window_event_, &stuck_event_, &range_event_}) {
    if (e->frames > 0) evs.push_back(*e);
  }
  return evs;
}

nlohmann::json Engine::results_json() const {
  nlohmann::json j;
  for (int d = 0; d < 2; ++d) {
    nlohmann::json dj = total_[d].to_json();
    nlohmann::json ids = nlohmann::json::object();
    for (const auto& [id, c] : per_id_[d]) {
      char key[16];
      std::snprintf(key, sizeof key, "0x%03X", id);
      ids[key] = c.to_json();
    }
    dj["per_id"] = ids;
    j[dir_name(d)] = dj;
  }
  j["flood"] = {{"a_sent", flood_sent_[0]},
                {"b_sent", flood_sent_[1]},
                {"a_failed", flood_failed_[0]},
                {"b_failed", flood_failed_[1]},
                {"period_ns", flood_period_ns_}};
  j["steps_seen"] = step_ + 1;
  j["first_frame_realtime_ns"] = first_frame_rt_;
  nlohmann::json evs = nlohmann::json::array();
  for (const auto& e : events()) evs.push_back(e.to_json());
  j["events"] = evs;
  return j;
}

}  // namespace imptrack::fault_proxy
