// The fault proxy's rules (sil/fault-proxy/rules.hpp) on frame sequences, with no socket: each
// rule's effect, the fault window in plant time, determinism by seed and independence of the
// rules' random streams, the rates against binomial bounds, the delay queue's ordering, the
// flood, the results JSON's keys, and bad rule specs refused with a message naming the option.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include "imptrack/protocol/messages.hpp"
#include "rules.hpp"

namespace {

namespace fp = imptrack::fault_proxy;
namespace proto = imptrack::protocol;
using imptrack::hal::CanFrame;

constexpr std::int64_t kMs = 1'000'000;

template <class M>
CanFrame frame_of(const M& m) {
  proto::Payload p{};
  proto::encode(m, p);
  CanFrame f;
  f.id = M::kId;
  f.len = proto::kFrameLen;
  for (std::size_t i = 0; i < proto::kFrameLen; ++i) f.data[i] = p[i];
  return f;
}

CanFrame sensor(long k) {
  proto::SensorMsg m;
  m.counter = static_cast<std::uint8_t>(k & 0xF);
  m.position = static_cast<std::int32_t>(1000 + 7 * k);
  m.velocity = static_cast<std::int32_t>(-3 * k);
  m.pressure = static_cast<std::int32_t>(20000 + k);
  return frame_of(m);
}

CanFrame plain(std::uint32_t id, std::uint8_t tag) {
  CanFrame f;
  f.id = id;
  f.len = 8;
  for (std::uint8_t i = 0; i < 8; ++i) f.data[i] = static_cast<std::uint8_t>(tag + i);
  return f;
}

// Frames fed to an engine, one plant step per millisecond of the fake clock: on side A
// REFERENCE, SENSOR and SYNC (the SENSOR advances plant time), then on side B COMMAND and STATUS.
struct Rig {
  fp::Engine engine;
  std::vector<fp::Transmit> out;
  std::int64_t now = 0;
  long k = 0;

  explicit Rig(fp::Config c) : engine(std::move(c)) {}

  void feed(int dir, const CanFrame& f) {
    engine.on_frame(dir, f, 1'000'000'000'000 + now, now, out);
  }
  void step() {
    feed(fp::kA2B, plain(proto::ReferenceMsg::kId, static_cast<std::uint8_t>(k)));
    feed(fp::kA2B, sensor(k));
    feed(fp::kA2B, plain(proto::SyncMsg::kId, static_cast<std::uint8_t>(k)));
    feed(fp::kB2A, plain(proto::CommandMsg::kId, static_cast<std::uint8_t>(k)));
    feed(fp::kB2A, plain(proto::StatusMsg::kId, static_cast<std::uint8_t>(k)));
    ++k;
    now += kMs;
    engine.on_clock(now, out);
  }
  void steps(long n) {
    for (long i = 0; i < n; ++i) step();
  }
  // Sends everything produced so far (every send succeeds), returns it.
  std::vector<fp::Transmit> take() {
    std::vector<fp::Transmit> t;
    t.swap(out);
    for (const auto& x : t) engine.sent(x, true);
    return t;
  }
};

// Plant time starts with the first SENSOR on side A (step 0): before it, no window is open.
void start_plant_time(fp::Engine& e) {
  std::vector<fp::Transmit> out;
  e.on_frame(fp::kA2B, sensor(0), 0, 0, out);
  e.flush(out);  // a delayed SENSOR too: the queue is empty again
  for (const auto& t : out) e.sent(t, true);
}

fp::Rule rule(const std::string& spec) {
  const auto r = fp::parse_prob_rule(spec, "--drop");
  EXPECT_TRUE(r.rule.has_value()) << r.error;
  return *r.rule;
}

std::size_t count_id(const std::vector<fp::Transmit>& t, std::uint32_t id) {
  return static_cast<std::size_t>(
      std::count_if(t.begin(), t.end(), [&](const fp::Transmit& x) { return x.frame.id == id; }));
}

// Binomial bounds: n p +- 5 sigma (a fixed-seed run; the bound is what a fair coin allows).
void expect_binomial(std::uint64_t hits, std::uint64_t n, double p) {
  const double mean = static_cast<double>(n) * p;
  const double sigma = std::sqrt(static_cast<double>(n) * p * (1.0 - p));
  EXPECT_GE(static_cast<double>(hits), mean - 5 * sigma) << "n " << n << " p " << p;
  EXPECT_LE(static_cast<double>(hits), mean + 5 * sigma) << "n " << n << " p " << p;
}

TEST(FaultRules, NoRulesForwardsEveryFrameUnchangedInOrder) {
  Rig r(fp::Config{});
  std::vector<CanFrame> in;
  for (long k = 0; k < 50; ++k) {
    in.push_back(plain(proto::ReferenceMsg::kId, static_cast<std::uint8_t>(k)));
    in.push_back(sensor(k));
    for (std::size_t i = in.size() - 2; i < in.size(); ++i) r.feed(fp::kA2B, in[i]);
    r.feed(fp::kB2A, plain(proto::CommandMsg::kId, static_cast<std::uint8_t>(k)));
  }
  const auto t = r.take();
  ASSERT_EQ(t.size(), 150u);
  std::size_t a = 0;
  for (const auto& x : t) {
    if (x.dir == fp::kA2B) {
      EXPECT_EQ(x.port, 1);  // towards the firmware's bus
      EXPECT_TRUE(x.frame == in[a++]);
    } else {
      EXPECT_EQ(x.port, 0);
      EXPECT_EQ(x.frame.id, proto::CommandMsg::kId);
    }
    EXPECT_FALSE(x.corrupted);
  }
  EXPECT_EQ(r.engine.total(fp::kA2B).received, 100u);
  EXPECT_EQ(r.engine.total(fp::kA2B).forwarded, 100u);
  EXPECT_EQ(r.engine.total(fp::kB2A).forwarded, 50u);
  EXPECT_EQ(r.engine.per_id(fp::kA2B).at(proto::SensorMsg::kId).forwarded, 50u);
  EXPECT_EQ(r.engine.steps_seen(), 50);
  EXPECT_TRUE(r.engine.events().empty());
  EXPECT_FALSE(r.engine.next_due_ns().has_value());
}

TEST(FaultRules, DropActsOnlyInsideTheWindowOfPlantTime) {
  fp::Config c;
  c.rate_hz = 1000;
  c.from_s = 0.010;  // steps [10, 20)
  c.until_s = 0.020;
  c.drops = {rule("a2b:0x101:1")};
  Rig r(c);
  r.steps(30);
  const auto t = r.take();
  EXPECT_EQ(count_id(t, proto::SensorMsg::kId), 20u);
  EXPECT_EQ(count_id(t, proto::ReferenceMsg::kId), 30u);  // not named
  EXPECT_EQ(count_id(t, proto::CommandMsg::kId), 30u);    // other direction
  EXPECT_EQ(r.engine.total(fp::kA2B).dropped_random, 10u);
  const auto ev = r.engine.events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, "window");
  EXPECT_EQ(ev[0].frames, 10);
  EXPECT_EQ(ev[0].first_step, 10);
  EXPECT_EQ(ev[0].last_step, 19);
  EXPECT_EQ(r.engine.from_step(), 10);
  EXPECT_EQ(r.engine.until_step(), 20);
}

TEST(FaultRules, StarSparesSyncNamingItFaultsIt) {
  fp::Config c;
  c.drops = {rule("both:*:1")};
  Rig r(c);
  r.steps(20);
  auto t = r.take();
  // Every SYNC, and the first REFERENCE: it precedes the first SENSOR, so plant time (step -1)
  // has not reached the window yet.
  ASSERT_EQ(t.size(), 21u);
  EXPECT_EQ(t[0].frame.id, proto::ReferenceMsg::kId);
  for (std::size_t i = 1; i < t.size(); ++i) EXPECT_EQ(t[i].frame.id, proto::SyncMsg::kId);

  fp::Config c2;
  c2.drops = {rule("a2b:0x070:1")};
  Rig r2(c2);
  r2.steps(20);
  t = r2.take();
  EXPECT_EQ(count_id(t, proto::SyncMsg::kId), 0u);
  EXPECT_EQ(t.size(), 80u);
}

TEST(FaultRules, DropRateWithinBinomialBoundsForSeveralSeeds) {
  for (std::uint64_t seed : {1u, 2u, 77u}) {
    fp::Config c;
    c.seed = seed;
    c.drops = {rule("a2b:0x101:0.1")};
    fp::Engine e(c);
    std::vector<fp::Transmit> out;
    const std::uint64_t n = 100'000;
    for (std::uint64_t k = 0; k < n; ++k) {
      e.on_frame(fp::kA2B, sensor(static_cast<long>(k)), 0, 0, out);
    }
    EXPECT_EQ(e.total(fp::kA2B).dropped_random + out.size(), n);
    expect_binomial(e.total(fp::kA2B).dropped_random, n, 0.1);
  }
}

TEST(FaultRules, DuplicateAndBitflipRatesWithinBinomialBounds) {
  fp::Config c;
  c.dups = {rule("b2a:0x180:0.05")};
  c.flips = {rule("b2a:0x180:0.01")};
  fp::Engine e(c);
  start_plant_time(e);
  std::vector<fp::Transmit> out, all;
  const std::uint64_t n = 100'000;
  std::uint64_t originals_flipped = 0;
  for (std::uint64_t k = 0; k < n; ++k) {
    out.clear();
    e.on_frame(fp::kB2A, plain(proto::CommandMsg::kId, static_cast<std::uint8_t>(k)), 0, 0, out);
    ASSERT_GE(out.size(), 1u);
    ASSERT_LE(out.size(), 2u);  // the original, and its copy at once (no copy delay)
    if (out[0].corrupted) ++originals_flipped;
    if (out.size() == 2) {
      EXPECT_TRUE(out[1].frame == out[0].frame);  // a copy of what was sent
    }
    for (const auto& t : out) {
      e.sent(t, true);
      all.push_back(t);
    }
  }
  const auto& tc = e.total(fp::kB2A);
  expect_binomial(tc.duplicated, n, 0.05);
  expect_binomial(originals_flipped, n, 0.01);
  EXPECT_EQ(tc.forwarded, n + tc.duplicated);
  // A corrupted frame that is also duplicated is corrupted in both copies, and counts twice.
  const auto flipped = static_cast<std::uint64_t>(
      std::count_if(all.begin(), all.end(), [](const fp::Transmit& t) { return t.corrupted; }));
  EXPECT_EQ(tc.corrupted, flipped);
  EXPECT_GT(flipped, originals_flipped);
}

TEST(FaultRules, SameSeedSameFaultsOtherSeedOtherFaults) {
  auto run = [](std::uint64_t seed) {
    fp::Config c;
    c.seed = seed;
    c.drops = {rule("both:*:0.2")};
    c.flips = {rule("both:*:0.1")};
    c.dups = {rule("both:*:0.1")};
    c.jitter_us = 500;
    Rig r(c);
    r.steps(500);
    r.engine.flush(r.out);
    std::vector<std::pair<std::uint32_t, std::vector<std::uint8_t>>> seq;
    for (const auto& t : r.take()) {
      seq.push_back(
          {t.frame.id, std::vector<std::uint8_t>(t.frame.data.begin(), t.frame.data.end())});
    }
    return std::make_pair(seq, r.engine.results_json().dump());
  };
  const auto a = run(5), b = run(5), other = run(6);
  EXPECT_EQ(a.first, b.first);
  EXPECT_EQ(a.second, b.second);
  EXPECT_NE(a.first, other.first);
}

TEST(FaultRules, OneRuleDoesNotChangeAnothersPattern) {
  // Which SENSOR frames are dropped depends on (seed, kind, dir, ID, index) only: adding a
  // bitflip and a duplicate rule leaves the dropped set as it was.
  auto dropped = [](bool more) {
    fp::Config c;
    c.drops = {rule("a2b:0x101:0.3")};
    if (more) {
      c.flips = {rule("both:*:0.5")};
      c.dups = {rule("both:*:0.5")};
    }
    Rig r(c);
    r.steps(2000);
    std::set<long> kept;
    for (const auto& t : r.take()) {
      if (t.frame.id == proto::SensorMsg::kId && !t.corrupted) {
        proto::SensorMsg m;
        if (proto::decode(t.frame.data.data(), t.frame.len, m) == proto::DecodeError::kOk) {
          kept.insert((m.position - 1000) / 7);
        }
      }
    }
    return std::make_pair(kept, r.engine.total(fp::kA2B).dropped_random);
  };
  const auto plain_drop = dropped(false), with_more = dropped(true);
  EXPECT_EQ(plain_drop.second, with_more.second);
  // The uncorrupted survivors with more rules are a subset of the survivors without.
  EXPECT_TRUE(std::includes(plain_drop.first.begin(), plain_drop.first.end(),
                            with_more.first.begin(), with_more.first.end()));
  EXPECT_GT(with_more.first.size(), 0u);
}

TEST(FaultRules, BurstDropsNConsecutiveFramesFromPlantTimeOnce) {
  fp::Config c;
  c.from_s = 100;  // the window never opens: bursts act outside it
  const auto b = fp::parse_burst("a2b:0x101:0.005:7");
  ASSERT_TRUE(b.rule) << b.error;
  c.bursts = {*b.rule};
  Rig r(c);
  r.steps(40);
  const auto t = r.take();
  std::vector<long> got;
  for (const auto& x : t) {
    if (x.frame.id != proto::SensorMsg::kId) continue;
    proto::SensorMsg m;
    ASSERT_EQ(proto::decode(x.frame.data.data(), x.frame.len, m), proto::DecodeError::kOk);
    got.push_back((m.position - 1000) / 7);
  }
  ASSERT_EQ(got.size(), 33u);
  for (long k = 0; k < 5; ++k) EXPECT_EQ(got[static_cast<std::size_t>(k)], k);
  for (long k = 5; k < 33; ++k) EXPECT_EQ(got[static_cast<std::size_t>(k)], k + 7);
  EXPECT_EQ(r.engine.total(fp::kA2B).dropped_burst, 7u);
  const auto ev = r.engine.events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, "burst");
  EXPECT_EQ(ev[0].frames, 7);
  EXPECT_EQ(ev[0].first_step, 5);
  EXPECT_EQ(ev[0].last_step, 11);
  EXPECT_EQ(ev[0].last_rx_realtime_ns - ev[0].first_rx_realtime_ns, 6 * kMs);
}

TEST(FaultRules, JitterDelaysWithinBoundKeepsPerIdOrderAndReleasesOnTheClock) {
  fp::Config c;
  c.jitter_us = 3000;  // 3 ms: frames of different IDs overtake each other
  fp::Engine e(c);
  std::vector<fp::Transmit> out;
  std::int64_t now = 0;
  const int n = 2000;
  for (int k = 0; k < n; ++k) {
    e.on_frame(fp::kA2B, sensor(k), 0, now, out);
    e.on_frame(fp::kA2B, plain(proto::ReferenceMsg::kId, static_cast<std::uint8_t>(k)), 0, now,
               out);
    // The clock in 100 us ticks, as the poll loop would wake.
    for (int tick = 0; tick < 10; ++tick) {
      now += kMs / 10;
      e.on_clock(now, out);
      // Nothing due is left behind.
      if (const auto due = e.next_due_ns()) {
        EXPECT_GT(*due, now);
      }
    }
  }
  e.flush(out);
  EXPECT_EQ(e.total(fp::kA2B).delayed, 2u * n);
  ASSERT_EQ(out.size(), 2u * n);
  long prev_sensor = -1;
  int prev_ref = -1;
  bool overtaken = false;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto& f = out[i].frame;
    if (f.id == proto::SensorMsg::kId) {
      proto::SensorMsg m;
      ASSERT_EQ(proto::decode(f.data.data(), f.len, m), proto::DecodeError::kOk);
      const long k = (m.position - 1000) / 7;
      EXPECT_EQ(k, prev_sensor + 1);  // per-ID order kept
      prev_sensor = k;
    } else {
      const int k = (f.data[0] - prev_ref - 1) & 0xFF;
      EXPECT_EQ(k, 0);
      prev_ref = f.data[0];
      if (prev_sensor >= 0 && (prev_sensor & 0xFF) != ((f.data[0]) & 0xFF)) overtaken = true;
    }
  }
  EXPECT_TRUE(overtaken);  // different IDs are independent
}

TEST(FaultRules, JitterReleaseTimeIsDrawDelayAndNeverEarly) {
  fp::Config c;
  c.jitter_us = 800;
  c.seed = 9;
  fp::Engine e(c);
  start_plant_time(e);
  std::vector<fp::Transmit> out;
  e.on_frame(fp::kB2A, plain(proto::CommandMsg::kId, 1), 0, 5 * kMs, out);
  const auto expect_ns = static_cast<std::int64_t>(
      fp::u01(fp::draw(9, fp::kJitter, fp::kB2A, proto::CommandMsg::kId, 0)) * 800e3);
  if (expect_ns == 0) {
    ASSERT_EQ(out.size(), 1u);
    return;
  }
  EXPECT_TRUE(out.empty());
  ASSERT_TRUE(e.next_due_ns().has_value());
  EXPECT_EQ(*e.next_due_ns(), 5 * kMs + expect_ns);
  e.on_clock(5 * kMs + expect_ns - 1, out);
  EXPECT_TRUE(out.empty());
  e.on_clock(5 * kMs + expect_ns, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].port, 0);
}

TEST(FaultRules, PaceOrderKeepsSyncAndStatusBehindTheirDirection) {
  fp::Config c;
  c.jitter_us = 900;
  c.pace_order = true;
  fp::Engine e(c);
  std::vector<fp::Transmit> out;
  std::int64_t now = 0;
  for (int k = 0; k < 1000; ++k) {
    // One cycle: the frames before SYNC / STATUS must all leave before them.
    e.on_frame(fp::kA2B, plain(proto::ReferenceMsg::kId, static_cast<std::uint8_t>(k)), 0, now,
               out);
    e.on_frame(fp::kA2B, sensor(k), 0, now, out);
    e.on_frame(fp::kA2B, plain(proto::SyncMsg::kId, static_cast<std::uint8_t>(k)), 0, now, out);
    e.on_frame(fp::kB2A, plain(proto::CommandMsg::kId, static_cast<std::uint8_t>(k)), 0, now, out);
    e.on_frame(fp::kB2A, plain(proto::StatusMsg::kId, static_cast<std::uint8_t>(k)), 0, now, out);
    for (int tick = 0; tick < 10; ++tick) {
      now += kMs / 10;
      e.on_clock(now, out);
    }
  }
  e.flush(out);
  ASSERT_EQ(out.size(), 5000u);
  int a_since_sync = 0, b_since_status = 0;
  for (const auto& t : out) {
    if (t.dir == fp::kA2B) {
      if (t.frame.id == proto::SyncMsg::kId) {
        EXPECT_EQ(a_since_sync, 2);  // this cycle's REFERENCE and SENSOR came first
        a_since_sync = 0;
      } else {
        ++a_since_sync;
      }
    } else if (t.frame.id == proto::StatusMsg::kId) {
      EXPECT_EQ(b_since_status, 1);
      b_since_status = 0;
    } else {
      ++b_since_status;
    }
  }
}

TEST(FaultRules, DuplicateSendsASecondCopyAfterTheDelay) {
  fp::Config c;
  c.dups = {rule("b2a:0x180:1")};
  c.dup_delay_us = 200;
  fp::Engine e(c);
  start_plant_time(e);
  std::vector<fp::Transmit> out;
  const CanFrame f = plain(proto::CommandMsg::kId, 42);
  e.on_frame(fp::kB2A, f, 0, kMs, out);
  ASSERT_EQ(out.size(), 1u);  // the original at once
  EXPECT_EQ(*e.next_due_ns(), kMs + 200'000);
  e.on_clock(kMs + 199'999, out);
  EXPECT_EQ(out.size(), 1u);
  e.on_clock(kMs + 200'000, out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_TRUE(out[1].frame == f);
  EXPECT_EQ(e.total(fp::kB2A).duplicated, 1u);
}

TEST(FaultRules, BitflipFlipsExactlyOneBitAndCountsOnlySentFrames) {
  fp::Config c;
  c.flips = {rule("a2b:0x101:1")};
  fp::Engine e(c);
  std::vector<fp::Transmit> out;
  std::set<unsigned> bits;
  for (long k = 0; k < 2000; ++k) {
    const CanFrame f = sensor(k);
    out.clear();
    e.on_frame(fp::kA2B, f, 0, 0, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_TRUE(out[0].corrupted);
    int diff = 0;
    for (unsigned i = 0; i < 8; ++i) {
      const unsigned x = static_cast<unsigned>(f.data[i] ^ out[0].frame.data[i]);
      diff += __builtin_popcount(x);
      if (x != 0) bits.insert(i * 8 + static_cast<unsigned>(__builtin_ctz(x)));
    }
    EXPECT_EQ(diff, 1);
    proto::SensorMsg m;
    EXPECT_EQ(proto::decode(out[0].frame.data.data(), out[0].frame.len, m),
              proto::DecodeError::kCrcError);  // CRC-8 detects every single-bit error
    e.sent(out[0], k % 2 == 0);                // every second send fails
  }
  EXPECT_EQ(bits.size(), 64u);  // uniform over the 64 data bits: all of them hit
  EXPECT_EQ(e.total(fp::kA2B).corrupted, 1000u);
  EXPECT_EQ(e.total(fp::kA2B).forwarded, 1000u);
  EXPECT_EQ(e.total(fp::kA2B).send_failures, 1000u);
  // A frame without data cannot be flipped.
  CanFrame empty;
  empty.id = proto::SensorMsg::kId;
  out.clear();
  e.on_frame(fp::kA2B, empty, 0, 0, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(out[0].corrupted);
}

TEST(FaultRules, StuckSensorRepeatsTheFirstWindowValueWithOwnCounterAndValidCrc) {
  fp::Config c;
  c.from_s = 0.003;
  c.until_s = 0.008;
  c.stuck_sensor = true;
  Rig r(c);
  r.steps(12);
  std::vector<proto::SensorMsg> got;
  for (const auto& t : r.take()) {
    if (t.frame.id != proto::SensorMsg::kId) continue;
    proto::SensorMsg m;
    ASSERT_EQ(proto::decode(t.frame.data.data(), t.frame.len, m), proto::DecodeError::kOk);
    got.push_back(m);
  }
  ASSERT_EQ(got.size(), 12u);
  for (long k = 0; k < 12; ++k) {
    const auto& m = got[static_cast<std::size_t>(k)];
    EXPECT_EQ(m.counter, k & 0xF);  // the alive counter still advances
    const long src = (k >= 3 && k < 8) ? 3 : k;
    EXPECT_EQ(m.position, 1000 + 7 * src) << k;
    EXPECT_EQ(m.velocity, -3 * src);
    EXPECT_EQ(m.pressure, 20000 + src);
  }
  EXPECT_EQ(r.engine.total(fp::kA2B).stuck, 5u);
  const auto ev = r.engine.events();
  ASSERT_EQ(ev.size(), 2u);  // the window and the stuck sensor
  EXPECT_EQ(ev[1].kind, "stuck_sensor");
  EXPECT_EQ(ev[1].first_step, 3);
  EXPECT_EQ(ev[1].last_step, 7);
}

TEST(FaultRules, RangeSensorForcesThePositionOnly) {
  fp::Config c;
  c.range_sensor_m = 0.18;
  Rig r(c);
  r.steps(5);
  std::size_t n = 0;
  for (const auto& t : r.take()) {
    if (t.frame.id != proto::SensorMsg::kId) continue;
    proto::SensorMsg m;
    ASSERT_EQ(proto::decode(t.frame.data.data(), t.frame.len, m), proto::DecodeError::kOk);
    EXPECT_EQ(m.position, proto::SensorMsg::kPosition.to_raw(0.18));
    EXPECT_EQ(m.velocity, -3 * static_cast<long>(n));
    EXPECT_EQ(m.counter, n & 0xF);
    ++n;
  }
  EXPECT_EQ(n, 5u);
  EXPECT_EQ(r.engine.total(fp::kA2B).out_of_range, 5u);
  ASSERT_EQ(r.engine.events().back().kind, "sensor_out_of_range");
}

bool protocol_id(std::uint32_t id) {
  return id == proto::ReferenceMsg::kId || id == proto::SensorMsg::kId ||
         id == proto::CommandMsg::kId || id == proto::StatusMsg::kId || id == proto::SyncMsg::kId;
}

TEST(FaultRules, PlantTimeFloodSendsFForeignFramesPerSensorOnEachSide) {
  fp::Config c;
  c.flood_factor = 3;
  c.flood_plant_time = true;
  c.flood_side = fp::FloodSide::kB;
  c.from_s = 0.010;
  c.until_s = 0.030;
  Rig r(c);
  r.steps(40);
  std::size_t flood = 0;
  std::set<std::uint32_t> ids;
  for (const auto& t : r.take()) {
    if (t.dir >= 0) continue;
    ++flood;
    EXPECT_EQ(t.port, 1);  // side b only
    EXPECT_FALSE(protocol_id(t.frame.id));
    EXPECT_LT(t.frame.id, 0x800u);
    EXPECT_LE(t.frame.len, 8u);
    ids.insert(t.frame.id);
  }
  EXPECT_EQ(flood, 60u);  // 3 per plant step, 20 steps
  EXPECT_EQ(r.engine.flood_sent(1), 60u);
  EXPECT_EQ(r.engine.flood_sent(0), 0u);
  EXPECT_GT(ids.size(), 30u);
  EXPECT_EQ(r.engine.total(fp::kA2B).forwarded, 120u);  // the protocol's frames all pass
}

TEST(FaultRules, WallClockFloodRunsAtFTimesTheFrameRate) {
  fp::Config c;
  c.flood_factor = 10;
  c.rate_hz = 1000;
  c.time_scale = 2.0;  // wall frame rate 500 Hz: a round every 200 us
  fp::Engine e(c);
  EXPECT_EQ(e.flood_period_ns(), 200'000);
  std::vector<fp::Transmit> out;
  // Window open from step 0: one SENSOR starts plant time.
  e.on_frame(fp::kA2B, sensor(0), 0, 0, out);
  out.clear();
  for (std::int64_t now = 1; now <= 100 * kMs; now += 50'000) e.on_clock(now, out);
  // Rounds at 1 ns, then every 200 us up to 100 ms: 500 rounds, two sides each.
  EXPECT_EQ(out.size(), 1000u);
  for (const auto& t : out) EXPECT_FALSE(protocol_id(t.frame.id));
  ASSERT_TRUE(e.next_due_ns().has_value());
  EXPECT_GT(*e.next_due_ns(), 100 * kMs);
}

TEST(FaultRules, ResultsJsonHasTheProxysKeys) {
  fp::Config c;
  c.drops = {rule("a2b:0x101:0.5")};
  Rig r(c);
  r.steps(10);
  r.take();
  const auto j = r.engine.results_json();
  for (const char* k : {"a2b", "b2a", "flood", "steps_seen", "first_frame_realtime_ns", "events"}) {
    EXPECT_TRUE(j.contains(k)) << k;
  }
  for (const char* k :
       {"received", "forwarded", "dropped_random", "dropped_burst", "delayed", "duplicated",
        "corrupted", "stuck", "out_of_range", "send_failures", "per_id"}) {
    EXPECT_TRUE(j["a2b"].contains(k)) << k;
  }
  EXPECT_TRUE(j["a2b"]["per_id"].contains("0x101"));
  for (const char* k : {"a_sent", "b_sent", "a_failed", "b_failed", "period_ns"}) {
    EXPECT_TRUE(j["flood"].contains(k)) << k;
  }
  EXPECT_EQ(j["steps_seen"], 10);
  EXPECT_EQ(j["a2b"]["received"], 30);
  const auto& ev = j["events"];
  ASSERT_EQ(ev.size(), 1u);
  for (const char* k : {"kind", "dir", "id", "frames", "first_step", "last_step",
                        "first_rx_realtime_ns", "last_rx_realtime_ns"}) {
    EXPECT_TRUE(ev[0].contains(k)) << k;
  }
  EXPECT_EQ(ev[0]["dir"], "both");
}

TEST(FaultRules, RuleSpecsParsed) {
  auto r = fp::parse_prob_rule("b2a:0x180:0.25", "--duplicate");
  ASSERT_TRUE(r.rule) << r.error;
  EXPECT_EQ(r.rule->dir, fp::kB2A);
  EXPECT_EQ(r.rule->id, 0x180);
  EXPECT_DOUBLE_EQ(r.rule->p, 0.25);
  r = fp::parse_prob_rule("both:*:0", "--drop");
  ASSERT_TRUE(r.rule) << r.error;
  EXPECT_EQ(r.rule->dir, -1);
  EXPECT_EQ(r.rule->id, -1);
  r = fp::parse_prob_rule("a2b:257:1", "--drop");  // decimal IDs too
  ASSERT_TRUE(r.rule);
  EXPECT_EQ(r.rule->id, 0x101);
  auto b = fp::parse_burst("a2b:0x101:2.5:50");
  ASSERT_TRUE(b.rule) << b.error;
  EXPECT_DOUBLE_EQ(b.rule->t, 2.5);
  EXPECT_EQ(b.rule->n, 50);
}

void expect_refused(const fp::ParsedRule& r, const std::string& want) {
  EXPECT_FALSE(r.rule.has_value());
  EXPECT_NE(r.error.find(want), std::string::npos)
      << "error '" << r.error << "' lacks '" << want << "'";
  EXPECT_EQ(r.error.find('\n'), std::string::npos);
}

TEST(FaultRules, BadRuleSpecsRefusedNamingTheOptionAndRange) {
  expect_refused(fp::parse_prob_rule("a2b:0x101", "--bitflip"),
                 "--bitflip wants DIR:ID:P, got 'a2b:0x101'");
  expect_refused(fp::parse_prob_rule("a2b:0x101:0.1:3", "--drop"), "--drop wants DIR:ID:P");
  expect_refused(fp::parse_prob_rule("x2y:0x101:0.1", "--drop"),
                 "--drop: direction must be a2b, b2a or both: 'x2y'");
  expect_refused(fp::parse_prob_rule("a2b:0xZZ:0.1", "--drop"), "--drop: bad ID '0xZZ'");
  expect_refused(fp::parse_prob_rule("a2b:0x20000000:0.1", "--drop"), "--drop: bad ID");
  expect_refused(fp::parse_prob_rule("a2b::0.1", "--drop"), "--drop: bad ID ''");
  expect_refused(fp::parse_prob_rule("a2b:0x101:abc", "--drop"), "--drop: not a number: 'abc'");
  expect_refused(fp::parse_prob_rule("a2b:0x101:0.5x", "--drop"), "--drop: not a number: '0.5x'");
  expect_refused(fp::parse_prob_rule("a2b:0x101:nan", "--drop"),
                 "--drop P must be a finite number in [0, 1], got nan");
  expect_refused(fp::parse_prob_rule("a2b:0x101:2", "--duplicate"),
                 "--duplicate P must be a finite number in [0, 1], got 2");
  expect_refused(fp::parse_prob_rule("a2b:0x101:-0.1", "--drop"),
                 "--drop P must be a finite number in [0, 1]");
  expect_refused(fp::parse_burst("a2b:0x101:2"), "--burst wants DIR:ID:T:N, got 'a2b:0x101:2'");
  expect_refused(fp::parse_burst("up:0x101:2:5"), "--burst: direction must be");
  expect_refused(fp::parse_burst("a2b:0x101:-1:5"),
                 "--burst T must be a finite number in [0, 1000000] s of plant time, got -1");
  expect_refused(fp::parse_burst("a2b:0x101:inf:5"), "--burst T must be a finite number");
  expect_refused(fp::parse_burst("a2b:0x101:t:5"), "--burst T: not a number: 't'");
  expect_refused(fp::parse_burst("a2b:0x101:2:0"),
                 "--burst N must be an integer in [1, 1000000000] frames, got 0");
  expect_refused(fp::parse_burst("a2b:0x101:2:99999999999"),
                 "--burst N must be an integer in [1, 1000000000]");
  expect_refused(fp::parse_burst("a2b:0x101:2:2.5"),
                 "--burst N must be an integer in [1, 1000000000] frames, got '2.5'");
  expect_refused(fp::parse_burst("a2b:0x101:2:-1"), "--burst N must be an integer");
  expect_refused(fp::parse_burst("a2b:0x101:2:"), "--burst N must be an integer");
}

}  // namespace
