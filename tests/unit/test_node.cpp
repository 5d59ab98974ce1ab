// The firmware's run-time (imptrack/app/node.hpp) on the fake bus and a manual clock: each
// mode's cycle trigger, watchdog and timeout, the boot-up STATUS, the heartbeat rate, overrun
// counting, the idle timeout, error frames, and the SYNC counter in STATUS; through the blocking
// run() and through the non-blocking entries.
#include "imptrack/app/node.hpp"

#include <gtest/gtest.h>

#include <cerrno>
#include <cstdint>
#include <deque>
#include <vector>

#include "imptrack/app/axis.hpp"
#include "imptrack/hal/fake_can.hpp"
#include "imptrack/hal/fake_clock.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack_test/axis_params.hpp"

namespace imptrack::app {
namespace {

namespace hal = imptrack::hal;
using namespace protocol;
using AxisD = Axis<double, double>;
using hal::CanFrame;
using hal::fake::FakeCanBus;
using hal::fake::FakeCanPort;
using hal::fake::FakeClock;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kRealOffset = 1'700'000'000'000'000'000;  // realtime = monotonic + this

// A fake port that behaves like a blocking receive on a real bus with scheduled senders: frames
// are queued with the (monotonic) time they arrive and the receive timestamp they carry; a
// receive with a timeout advances the manual clock to the next arrival or to the timeout,
// whichever comes first, as a real wait would.
class ScriptedPort {
 public:
  ScriptedPort(FakeCanBus& bus, FakeClock& clock) : bus_(bus), clock_(clock) {
    hal::CanConfig cfg;
    cfg.interface = bus.name().c_str();
    EXPECT_TRUE(port_.open(bus, cfg).ok());
  }
  // `stamp_age_ns`: how long before its delivery the frame was received by the "kernel" (a
  // cycle starting late behind its sample).
  void at(std::int64_t t_ns, const CanFrame& f, std::int64_t stamp_age_ns = 0) {
    auto it = script_.begin();
    while (it != script_.end() && it->t <= t_ns) ++it;
    script_.insert(it, Item{t_ns, stamp_age_ns, f});
  }
  std::size_t pending() const { return script_.size(); }

  hal::Status send(const CanFrame& f) {
    bus_.set_time_ns(clock_.realtime_ns());
    return port_.send(f);
  }
  hal::Status receive(CanFrame& f, hal::RxInfo& info, std::int64_t timeout_ns) {
    ++receives_;
    deliver_due();
    hal::Status s = port_.receive(f, info, 0);
    if (s.code != hal::Errc::kTimeout || timeout_ns == 0) return s;
    std::int64_t target = timeout_ns < 0 ? INT64_MAX : clock_.monotonic_ns() + timeout_ns;
    if (!script_.empty() && script_.front().t < target) target = script_.front().t;
    if (target == INT64_MAX) return s;  // nothing will ever come: a test bug, not a hang
    if (target > clock_.monotonic_ns()) clock_.set_ns(target);
    deliver_due();
    return port_.receive(f, info, 0);
  }
  const hal::CanStats& stats() const { return port_.stats(); }
  bool is_open() const { return port_.is_open(); }
  int id() const { return port_.id(); }
  std::uint64_t receives() const { return receives_; }

 private:
  struct Item {
    std::int64_t t;
    std::int64_t age;
    CanFrame f;
  };
  void deliver_due() {
    while (!script_.empty() && script_.front().t <= clock_.monotonic_ns()) {
      const Item it = script_.front();
      script_.pop_front();
      bus_.set_time_ns(it.t + kRealOffset - it.age);
      bus_.inject(it.f);
    }
  }
  FakeCanBus& bus_;
  FakeClock& clock_;
  FakeCanPort port_;
  std::deque<Item> script_;
  std::uint64_t receives_ = 0;
};
static_assert(hal::CanPort<ScriptedPort>);

AxisD::Ctrl make_controller() {
  AxisD::Ctrl c;
  EXPECT_EQ(AxisD::Ctrl::create(test::axis_params(), c), ParamCheck::kOk);
  return c;
}

CanFrame frame(std::uint32_t id, const Payload& p) {
  CanFrame f;
  f.id = id;
  f.len = kFrameLen;
  for (std::size_t i = 0; i < kFrameLen; ++i) f.data[i] = p[i];
  return f;
}
CanFrame reference(std::uint8_t k, bool enable = true) {
  ReferenceMsg r;
  r.counter = static_cast<std::uint8_t>(k % kCounterModulo);
  r.position_ref = 0;
  r.enable_request = enable;
  Payload p{};
  encode(r, p);
  return frame(ReferenceMsg::kId, p);
}
// The pressure toggles by one LSB, as a live axis under load: values that all repeat while the
// command changes would be a stuck sensor (the supervision's frozen-sensor check).
CanFrame sensor(std::uint8_t k) {
  SensorMsg s;
  s.counter = static_cast<std::uint8_t>(k % kCounterModulo);
  s.pressure = static_cast<std::int32_t>(k & 1u);
  Payload p{};
  encode(s, p);
  return frame(SensorMsg::kId, p);
}
CanFrame sync(std::uint8_t k) {
  SyncMsg y;
  y.counter = static_cast<std::uint8_t>(k % kCounterModulo);
  Payload p{};
  encode(y, p);
  return frame(SyncMsg::kId, p);
}
StatusMsg status_of(const CanFrame& f) {
  StatusMsg m;
  EXPECT_EQ(decode(f.data.data(), f.len, m), DecodeError::kOk);
  return m;
}

struct Sent {
  std::int64_t t_ns;  // monotonic
  CanFrame f;
};

struct Rig {
  FakeCanBus bus;
  FakeClock clock;
  ScriptedPort port;
  AxisD axis;
  NodeConfig cfg;
  Node<AxisD, ScriptedPort, FakeClock> node;

  explicit Rig(NodeConfig c, const SupervisorConfig& sup = {})
      : port(bus, clock),
        axis(make_controller(), AxisD::make_gains(Scaling<3, 2>::identity(), *sup.sensor_layout),
             Scaling<3, 2>::identity(), sup),
        cfg(c),
        node(axis, port, clock, cfg) {
    clock.set_realtime_offset_ns(kRealOffset);
    clock.set_ns(1000 * kMs);
  }
  // What the node put on the bus, in order.
  std::vector<Sent> sent(std::uint32_t id) const {
    std::vector<Sent> v;
    for (const auto& l : bus.log()) {
      if (l.sender == port.id() && l.frame.id == id)
        v.push_back({l.timestamp_ns - kRealOffset, l.frame});
    }
    return v;
  }
  std::vector<std::uint32_t> sent_ids() const {
    std::vector<std::uint32_t> v;
    for (const auto& l : bus.log()) {
      if (l.sender == port.id()) v.push_back(l.frame.id);
    }
    return v;
  }
  // REFERENCE(k) and SENSOR(k) at t0 + k * period for k in [0, n).
  void stream(std::int64_t t0, std::int64_t period, int n, std::int64_t age = 0) {
    for (int k = 0; k < n; ++k) {
      port.at(t0 + k * period, reference(static_cast<std::uint8_t>(k)));
      port.at(t0 + k * period, sensor(static_cast<std::uint8_t>(k)), age);
    }
  }
};

NodeConfig config(NodeMode m) {
  NodeConfig c;
  c.mode = m;
  c.period_ns = 1 * kMs;
  c.sensor_timeout_ns = 1 * kMs + kMs / 2;
  c.sync_timeout_ns = 500 * kMs;
  c.idle_timeout_ns = 2'000 * kMs;
  c.status_every = 100;
  c.max_wait_ns = 100 * kMs;
  return c;
}

auto never() {
  return [] { return false; };
}

TEST(Node, ConfigValidity) {
  using N = Node<AxisD, ScriptedPort, FakeClock>;
  EXPECT_TRUE(N::is_valid(config(NodeMode::kTimer)));
  NodeConfig c = config(NodeMode::kTimer);
  c.period_ns = 0;
  EXPECT_FALSE(N::is_valid(c));
  c = config(NodeMode::kSensorSync);
  c.duration_ns = -1;
  EXPECT_FALSE(N::is_valid(c));
  c = config(NodeMode::kLockstep);
  c.max_wait_ns = 0;
  EXPECT_FALSE(N::is_valid(c));
}

TEST(Node, EveryModeAnnouncesItselfWithOneStatusFirst) {
  for (NodeMode m :
       {NodeMode::kLockstep, NodeMode::kSensorSync, NodeMode::kTimer, NodeMode::kSyncFrame}) {
    Rig r(config(m));
    r.node.start();
    const auto ids = r.sent_ids();
    ASSERT_EQ(ids.size(), 1u) << to_string(m);
    EXPECT_EQ(ids[0], StatusMsg::kId) << to_string(m);
    const StatusMsg st = status_of(r.sent(StatusMsg::kId)[0].f);
    EXPECT_EQ(st.counter, 0);
    EXPECT_EQ(st.state, ControllerState::kSafeState);
  }
}

TEST(Node, LockstepAnswersEverySensorAtOnceAndBeatsEveryHundredCycles) {
  Rig r(config(NodeMode::kLockstep));
  r.stream(1001 * kMs, kMs, 250);
  const NodeExit e = r.node.run(never());
  EXPECT_EQ(e, NodeExit::kIdle);
  const auto& c = r.node.counters();
  EXPECT_EQ(c.cycles, 250u);
  EXPECT_EQ(c.cycles_without_sensor, 0u);
  EXPECT_EQ(c.send_errors, 0u);
  const auto cmds = r.sent(CommandMsg::kId);
  ASSERT_EQ(cmds.size(), 250u);
  for (std::size_t k = 0; k < cmds.size(); ++k) {
    // Answered at the sensor's own instant (no clock advance inside the cycle), echoing its
    // counter.
    EXPECT_EQ(cmds[k].t_ns, 1001 * kMs + static_cast<std::int64_t>(k) * kMs);
    CommandMsg cm;
    ASSERT_EQ(decode(cmds[k].f.data.data(), cmds[k].f.len, cm), DecodeError::kOk);
    EXPECT_EQ(cm.sensor_counter, static_cast<std::uint8_t>(k % kCounterModulo));
  }
  // Boot-up, then one STATUS after cycles 100 and 200, sent right after that cycle's COMMAND;
  // then the idle STATUS every 100 ms until the idle timeout (2 s of silence).
  const auto st = r.sent(StatusMsg::kId);
  ASSERT_GE(st.size(), 3u);
  EXPECT_EQ(st[1].t_ns, cmds[99].t_ns);
  EXPECT_EQ(st[2].t_ns, cmds[199].t_ns);
  const std::int64_t last_rx = 1001 * kMs + 249 * kMs;
  std::size_t idle_statuses = 0;
  for (const auto& s : st) {
    if (s.t_ns > last_rx) {
      ++idle_statuses;
      EXPECT_EQ((s.t_ns - last_rx) % (100 * kMs), 0);
    }
  }
  EXPECT_EQ(idle_statuses, 20u);  // at +100 ms .. +2000 ms; the idle end at +2100 ms
  EXPECT_EQ(r.clock.monotonic_ns(), last_rx + 2100 * kMs);
  EXPECT_EQ(st.back().t_ns, last_rx + 2000 * kMs);
  // The order of frames of a heartbeat cycle: COMMAND, then STATUS.
  const auto ids = r.sent_ids();
  EXPECT_EQ(ids[0], StatusMsg::kId);
  EXPECT_EQ(ids[100], CommandMsg::kId);
  EXPECT_EQ(ids[101], StatusMsg::kId);
}

// The hydraulic layout without its pressure signal: a sensor set that provides x_p and v_p.
constexpr SensorLayout kNoPressure{
    "hydraulic_no_pressure",
    {kHydraulicSensor.x[0],
     kHydraulicSensor.x[1],
     {"Pressure", "P_L", "Pa", kHydraulicSensor.x[2].signal, false}}};

TEST(Node, RefusesToStartWhenTheLayoutLacksASignalTheParametersNeed) {
  // Full-state feedback needs all three; the layout provides two: the boot-up STATUS already
  // says FAULT with kSensorLayout, every SENSOR gets the null command in FAULT, and neither the
  // first EnableRequest nor a fault reset (its rising edge) starts the controller.
  EXPECT_EQ(kNoPressure.missing(kAllSignals), signal_bit(2));
  Rig r(config(NodeMode::kLockstep), supervisor_config(kNoPressure, kHydraulicLimits, kAllSignals));
  for (int k = 0; k < 120; ++k) {
    const bool enable = k < 40 || k >= 41;  // a fault reset at k = 41
    r.port.at(1001 * kMs + k * kMs, reference(static_cast<std::uint8_t>(k), enable));
    r.port.at(1001 * kMs + k * kMs, sensor(static_cast<std::uint8_t>(k)));
  }
  EXPECT_EQ(r.node.run(never()), NodeExit::kIdle);
  const auto st = r.sent(StatusMsg::kId);
  ASSERT_GE(st.size(), 2u);
  for (const auto& s : st) {
    const StatusMsg m = status_of(s.f);
    EXPECT_EQ(m.state, ControllerState::kFault);
    EXPECT_EQ(m.fault_code, static_cast<std::uint16_t>(FaultCode::kSensorLayout));
  }
  const auto cmds = r.sent(CommandMsg::kId);
  ASSERT_EQ(cmds.size(), 120u);
  for (const auto& c : cmds) {
    CommandMsg cm;
    ASSERT_EQ(decode(c.f.data.data(), c.f.len, cm), DecodeError::kOk);
    EXPECT_EQ(cm.state, ControllerState::kFault);
    EXPECT_EQ(cm.valve_voltage, 0);
  }
  EXPECT_FALSE(r.axis.running());
  EXPECT_EQ(r.axis.fault(), FaultCode::kSensorLayout);
  EXPECT_EQ(r.axis.counters().safe_state_entries, 0u);  // never left the safe state
}

TEST(Node, StartsWhenTheLayoutProvidesEverySignalTheParametersNeed) {
  // The same layout with parameters that need position and velocity only: no refusal, and the
  // absent pressure decodes as 0.
  Rig r(config(NodeMode::kLockstep),
        supervisor_config(kNoPressure, kHydraulicLimits, signal_bit(0) | signal_bit(1)));
  r.stream(1001 * kMs, kMs, 50);
  EXPECT_EQ(r.node.run(never()), NodeExit::kIdle);
  EXPECT_EQ(r.axis.fault(), FaultCode::kNone);
  EXPECT_TRUE(r.axis.running());
}

TEST(Node, LockstepStatusCountsErrorFramesAndStopsWhenTheBusGoes) {
  Rig r(config(NodeMode::kLockstep));
  r.node.start();
  CanFrame err;
  err.error = true;
  err.id = hal::can_err::kBusError;
  r.bus.inject(err);
  NodeExit e = NodeExit::kRunning;
  ASSERT_TRUE(r.node.poll(e));
  EXPECT_EQ(e, NodeExit::kRunning);
  EXPECT_EQ(r.node.counters().error_frames, 1u);
  EXPECT_EQ(r.node.counters().cycles, 0u);
  r.bus.set_up(false);
  ASSERT_TRUE(r.node.poll(e));
  EXPECT_EQ(e, NodeExit::kBusGone);
  EXPECT_EQ(r.node.counters().rx_errors, 1u);
}

TEST(Node, StopIsSeenWithinOneWait) {
  Rig r(config(NodeMode::kLockstep));
  int calls = 0;
  const NodeExit e = r.node.run([&] { return ++calls > 3; });
  EXPECT_EQ(e, NodeExit::kStopped);
  EXPECT_EQ(r.port.receives(), 3u);
  EXPECT_EQ(r.clock.monotonic_ns(), 1000 * kMs + 300 * kMs);  // three silent 100 ms waits
}

TEST(Node, PollHandlesOneEventAtATime) {
  Rig r(config(NodeMode::kLockstep));
  r.node.start();
  NodeExit e = NodeExit::kRunning;
  EXPECT_FALSE(r.node.poll(e));  // nothing received, deadline not reached
  r.bus.inject(reference(0));
  r.bus.inject(sensor(0));
  ASSERT_TRUE(r.node.poll(e));
  EXPECT_TRUE(r.sent(CommandMsg::kId).empty());  // REFERENCE alone: no cycle
  ASSERT_TRUE(r.node.poll(e));
  EXPECT_EQ(r.sent(CommandMsg::kId).size(), 1u);
  EXPECT_FALSE(r.node.poll(e));
  // The bus silent for max_wait: the idle STATUS is due.
  EXPECT_EQ(r.node.next_deadline_ns(), 1000 * kMs + 100 * kMs);
  r.clock.advance_ns(100 * kMs);
  ASSERT_TRUE(r.node.poll(e));
  EXPECT_EQ(e, NodeExit::kRunning);
  EXPECT_EQ(r.sent(StatusMsg::kId).size(), 2u);
}

TEST(Node, SendErrorsAreCounted) {
  NodeConfig c = config(NodeMode::kLockstep);
  Rig r(c);
  r.bus.fail_next_sends(1000, ENOBUFS);
  r.node.start();  // the boot-up STATUS fails
  r.bus.inject(reference(0));
  r.bus.inject(sensor(0));
  NodeExit e = NodeExit::kRunning;
  while (r.node.poll(e) && r.node.counters().cycles == 0) {
  }
  EXPECT_EQ(r.node.counters().cycles, 1u);
  EXPECT_EQ(r.node.counters().send_errors, 2u);  // STATUS and COMMAND
}

TEST(Node, SensorSyncTriggersOnSensorAndTheWatchdogRunsCyclesWithoutData) {
  NodeConfig c = config(NodeMode::kSensorSync);
  c.duration_ns = 20 * kMs;
  Rig r(c);
  // SENSOR at 1000.5 .. 1009.5 ms (10 samples), then the sensor goes silent.
  r.stream(1000 * kMs + kMs / 2, kMs, 10);
  const NodeExit e = r.node.run(never());
  EXPECT_EQ(e, NodeExit::kDuration);
  const auto cmds = r.sent(CommandMsg::kId);
  const auto& n = r.node.counters();
  // Ten cycles on SENSOR, each answered at its arrival; then the watchdog 1.5 periods after the
  // last SENSOR (1011.0 ms) and every period after that until the 20 ms run ends (1020 ms).
  ASSERT_GE(cmds.size(), 10u);
  for (int k = 0; k < 10; ++k)
    EXPECT_EQ(cmds[static_cast<std::size_t>(k)].t_ns, 1000 * kMs + kMs / 2 + k * kMs);
  EXPECT_EQ(n.cycles_without_sensor, 10u);  // 1011, 1012, ..., 1020 ms
  EXPECT_EQ(n.cycles, 20u);
  EXPECT_EQ(n.overruns, 0u);
  EXPECT_EQ(r.axis.counters().no_new_data, 10u);
  EXPECT_EQ(r.clock.monotonic_ns(), 1020 * kMs);
}

TEST(Node, SensorSyncCountsLateCyclesAsOverrunsAndReportsThemInStatus) {
  NodeConfig c = config(NodeMode::kSensorSync);
  c.duration_ns = 10 * kMs;
  c.status_every = 5;
  Rig r(c);
  // Samples whose receive timestamps lie 1.2 periods before the cycle sees them (k = 3, 4), and
  // one 0.9 periods before (k = 5: in its slot).
  for (int k = 0; k < 8; ++k) {
    const std::int64_t age = k == 3 || k == 4 ? 12 * kMs / 10 : (k == 5 ? 9 * kMs / 10 : 0);
    r.port.at(1001 * kMs + k * kMs, reference(static_cast<std::uint8_t>(k)));
    r.port.at(1001 * kMs + k * kMs, sensor(static_cast<std::uint8_t>(k)), age);
  }
  (void)r.node.run(never());
  EXPECT_EQ(r.node.counters().overruns, 2u);
  const auto st = r.sent(StatusMsg::kId);
  ASSERT_GE(st.size(), 2u);
  EXPECT_EQ(status_of(st[1].f).overruns, 2);  // the heartbeat after cycle 5
}

TEST(Node, TimerRunsOnItsGridDrainsTheQueueAndCountsSkippedDeadlines) {
  NodeConfig c = config(NodeMode::kTimer);
  Rig r(c);
  r.node.start();
  ASSERT_EQ(r.node.next_deadline_ns(), 1001 * kMs);
  // Two samples arrive before the first deadline: the newest SENSOR is answered.
  r.bus.inject(reference(0));
  r.bus.inject(sensor(0));
  r.bus.inject(reference(1));
  r.bus.inject(sensor(1));
  r.clock.set_ns(1001 * kMs);
  EXPECT_EQ(r.node.on_timeout(), NodeExit::kRunning);
  auto cmds = r.sent(CommandMsg::kId);
  ASSERT_EQ(cmds.size(), 1u);
  CommandMsg cm;
  ASSERT_EQ(decode(cmds[0].f.data.data(), cmds[0].f.len, cm), DecodeError::kOk);
  EXPECT_EQ(cm.sensor_counter, 1);
  EXPECT_EQ(r.axis.counters().sensor_ok, 2u);
  // The cycle overran until 1005.5 ms: the deadlines 1002, 1003, 1004 and 1005 ms are gone.
  r.clock.set_ns(1005 * kMs + kMs / 2);
  EXPECT_EQ(r.node.next_deadline_ns(), 1006 * kMs);
  EXPECT_EQ(r.node.counters().overruns, 4u);
  r.clock.set_ns(1006 * kMs);
  EXPECT_EQ(r.node.on_timeout(), NodeExit::kRunning);  // no new sample: no COMMAND
  EXPECT_EQ(r.node.counters().cycles, 2u);
  EXPECT_EQ(r.node.counters().cycles_without_sensor, 1u);
  EXPECT_EQ(r.sent(CommandMsg::kId).size(), 1u);
  Payload p{};
  r.axis.make_status(p);
  StatusMsg st;
  ASSERT_EQ(decode(p, kFrameLen, st), DecodeError::kOk);
  EXPECT_EQ(st.overruns, 4);
  // In time: nothing skipped.
  EXPECT_EQ(r.node.next_deadline_ns(), 1007 * kMs);
  EXPECT_EQ(r.node.counters().overruns, 4u);
}

TEST(Node, TimerRunEndsAfterItsDurationWithOneCyclePerPeriodAndHeartbeats) {
  NodeConfig c = config(NodeMode::kTimer);
  c.duration_ns = 250 * kMs;
  Rig r(c);
  r.stream(1000 * kMs + kMs / 2, kMs, 250);
  const NodeExit e = r.node.run(never());
  EXPECT_EQ(e, NodeExit::kDuration);
  EXPECT_EQ(r.node.counters().cycles, 250u);
  EXPECT_EQ(r.clock.sleeps(), 250u);
  EXPECT_EQ(r.node.counters().overruns, 0u);
  EXPECT_EQ(r.node.counters().cycles_without_sensor, 0u);
  const auto cmds = r.sent(CommandMsg::kId);
  ASSERT_EQ(cmds.size(), 250u);
  for (std::size_t k = 0; k < cmds.size(); ++k) {
    EXPECT_EQ(cmds[k].t_ns, 1001 * kMs + static_cast<std::int64_t>(k) * kMs);  // on the grid
  }
  EXPECT_EQ(r.sent(StatusMsg::kId).size(), 3u);  // boot-up, after cycles 100 and 200
}

TEST(Node, TimerEndsWhenTheBusIsSilentForTheIdleTimeout) {
  NodeConfig c = config(NodeMode::kTimer);
  c.idle_timeout_ns = 50 * kMs;
  Rig r(c);
  r.stream(1000 * kMs + kMs / 2, kMs, 10);
  EXPECT_EQ(r.node.run(never()), NodeExit::kIdle);
  // Last frame drained at 1010 ms; idle after more than 50 ms: the cycle at 1061 ms ends it.
  EXPECT_EQ(r.clock.monotonic_ns(), 1061 * kMs);
  EXPECT_EQ(r.node.counters().cycles, 61u);
}

TEST(Node, SensorSyncEndsWhenIdle) {
  NodeConfig c = config(NodeMode::kSensorSync);
  c.idle_timeout_ns = 20 * kMs;
  Rig r(c);
  r.stream(1001 * kMs, kMs, 5);  // last at 1005 ms
  EXPECT_EQ(r.node.run(never()), NodeExit::kIdle);
  EXPECT_GT(r.clock.monotonic_ns() - 1005 * kMs, 20 * kMs);
  EXPECT_LE(r.clock.monotonic_ns() - 1005 * kMs, 21 * kMs);
}

TEST(Node, SyncFrameCyclesOnSyncAndItsStatusCarriesTheSyncCounter) {
  NodeConfig c = config(NodeMode::kSyncFrame);
  c.idle_timeout_ns = 2'000 * kMs;
  Rig r(c);
  for (int k = 0; k < 30; ++k) {
    const std::int64_t t = 1001 * kMs + k * 3 * kMs;  // plant time runs at its own pace
    r.port.at(t, reference(static_cast<std::uint8_t>(k)));
    r.port.at(t, sensor(static_cast<std::uint8_t>(k)));
    r.port.at(t + kMs, sync(static_cast<std::uint8_t>(k + 7)));
  }
  CanFrame bad = sync(99);
  bad.data[0] ^= 0xFF;  // corrupted CRC: counted, no cycle
  r.port.at(1001 * kMs + 90 * kMs, bad);
  (void)r.node.run([&] { return r.port.pending() == 0 && r.clock.monotonic_ns() > 1100 * kMs; });
  const auto& n = r.node.counters();
  EXPECT_EQ(n.cycles, 30u);
  EXPECT_EQ(n.sync_errors, 1u);
  EXPECT_EQ(n.sync_losses, 0u);
  EXPECT_EQ(n.cycles_without_sensor, 0u);
  EXPECT_EQ(r.sent(CommandMsg::kId).size(), 30u);
  // Each cycle: COMMAND then the STATUS closing it, with SYNC's counter; no other heartbeat.
  const auto st = r.sent(StatusMsg::kId);
  ASSERT_EQ(st.size(), 31u);
  for (int k = 0; k < 30; ++k) {
    EXPECT_EQ(status_of(st[static_cast<std::size_t>(k + 1)].f).cycle_counter,
              (k + 7) % kCounterModulo);
    EXPECT_EQ(st[static_cast<std::size_t>(k + 1)].t_ns, 1001 * kMs + k * 3 * kMs + kMs);
  }
  const auto ids = r.sent_ids();
  EXPECT_EQ(ids[1], CommandMsg::kId);
  EXPECT_EQ(ids[2], StatusMsg::kId);
}

TEST(Node, SyncFrameWatchdogEntersTheSafeStateAndBeatsAtTenHertzUntilSyncReturns) {
  NodeConfig c = config(NodeMode::kSyncFrame);
  c.sync_timeout_ns = 50 * kMs;
  Rig r(c);
  // Enabled and running on SYNC for 40 cycles, then the master stops for 500 ms, then returns.
  int k = 0;
  std::int64_t t = 1001 * kMs;
  auto cycle_at = [&](std::int64_t when) {
    r.port.at(when, reference(static_cast<std::uint8_t>(k)));
    r.port.at(when, sensor(static_cast<std::uint8_t>(k)));
    r.port.at(when, sync(static_cast<std::uint8_t>(k)));
    ++k;
  };
  for (int i = 0; i < 40; ++i, t += kMs) cycle_at(t);
  const std::int64_t last_sync = t - kMs;
  t += 500 * kMs;
  const std::int64_t back = t;
  for (int i = 0; i < 5; ++i, t += kMs) cycle_at(t);
  (void)r.node.run([&] { return r.node.counters().cycles == 45; });
  const auto& n = r.node.counters();
  EXPECT_EQ(n.sync_losses, 1u);
  EXPECT_EQ(n.cycles, 45u);
  EXPECT_EQ(r.axis.fault(), FaultCode::kSensorTimeout);
  EXPECT_EQ(r.axis.counters().safe_state_entries, 1u);
  // While lost: a STATUS at last_sync + 50 ms, then every 100 ms, none reporting running.
  std::vector<std::int64_t> lost;
  for (const auto& s : r.sent(StatusMsg::kId)) {
    if (s.t_ns > last_sync && s.t_ns < back) {
      lost.push_back(s.t_ns);
      EXPECT_NE(status_of(s.f).state, ControllerState::kRunning);
    }
  }
  ASSERT_EQ(lost.size(), 5u);  // +50, +150, +250, +350, +450 ms
  EXPECT_EQ(lost[0], last_sync + 50 * kMs);
  for (std::size_t i = 1; i < lost.size(); ++i) EXPECT_EQ(lost[i] - lost[i - 1], 100 * kMs);
}

TEST(Node, SyncFrameMasterThatNeverStartedIsNoLoss) {
  NodeConfig c = config(NodeMode::kSyncFrame);
  c.sync_timeout_ns = 50 * kMs;
  c.idle_timeout_ns = 300 * kMs;
  Rig r(c);
  EXPECT_EQ(r.node.run(never()), NodeExit::kIdle);
  EXPECT_EQ(r.node.counters().sync_losses, 0u);
  EXPECT_EQ(r.node.counters().cycles, 0u);
  // Boot-up, then the lost-master STATUS at +50 ms and every 100 ms: +50, +150, +250, +350;
  // the idle time is looked at between waits, so the run ends after the wait to +350 ms.
  EXPECT_EQ(r.sent(StatusMsg::kId).size(), 5u);
  EXPECT_EQ(r.clock.monotonic_ns(), 1000 * kMs + 350 * kMs);
}

}  // namespace
}  // namespace imptrack::app
