// The firmware's run-time: what decides when the axis application (imptrack/app/axis.hpp) runs a
// control cycle, and what the node says on the bus besides COMMAND. One Node serves one Axis over
// one CAN port (the hal::CanPort concept) and one time base (the hal::Clock concept); the same
// code runs in the SIL program (SocketCAN, POSIX clocks), in the PIL image (a semihosting port
// over recorded frames), on a board (its CAN peripheral and timer) and in the unit tests (the
// fake bus and a manual clock).
//
// Modes (NodeConfig::mode):
//   kLockstep    event-driven: every SENSOR frame is answered by one COMMAND at once (the plant
//                advances only when the command has arrived). Bus silent for max_wait_ns: a
//                STATUS, so a plant that starts later sees this node.
//   kSensorSync  real time, the cycle triggered by the SENSOR frame's arrival (as a servo drive
//                synchronises to its sensor / SYNC message), with a watchdog: when no SENSOR
//                arrived sensor_timeout_ns after the last one, a cycle on no new data runs, then
//                one per period while the data stays away. A SENSOR whose cycle starts more than
//                a period after its receive timestamp is an overrun.
//   kTimer       real time, free-running absolute deadlines at the period: each cycle drains the
//                receive queue and answers the newest SENSOR. Deadlines already passed when the
//                next one is armed (the cycle overran) are skipped and counted, and the schedule
//                stays on its grid (no drift, no burst of catch-up cycles).
//   kSyncFrame   paced by the bus: one cycle per SYNC frame (0x070), each closed by a STATUS
//                carrying the SYNC's counter; no SYNC for sync_timeout_ns: safe state
//                (Axis::time_base_lost) and a STATUS every 100 ms until SYNC is back.
//   Every mode announces the node with one STATUS at start(); the periodic modes and lockstep
//   send a STATUS heartbeat every status_every cycles (0: none).
//
// Execution context. A Node is not thread-safe and not reentrant: every entry (start, on_frame,
// on_rx_error, on_timeout, next_deadline_ns, poll, run) is called from one context at a time.
//   run(stop)   blocking (start() + serve(stop)): the whole life of the node in one loop (a thread
//   of the SIL program,
//               or a board's main loop). It blocks only inside port.receive() (at most
//               max_wait_ns, so `stop` is seen at that rate) and clock.sleep_until() (timer mode,
//               one period at most).
//   on_*/poll/drain  non-blocking: a caller with its own event loop (an in-process lockstep runner
//               without threads, a board's main loop woken by the CAN RX and timer interrupts)
//               hands the node one received frame, one receive error or one timeout (when the
//               clock passed next_deadline_ns()). None of them waits, except that timer mode's
//               on_timeout drains the port with zero-timeout receives.
// On an MCU the interrupt handlers only move frames into the port's queue and note the timer
// tick; the Node itself (supervision, controller step, encoding) runs in thread mode, never in
// the ISR, so a cycle can be preempted by the next frame's reception but not by itself.
//
// Freestanding: no heap, no exceptions, no RTTI (instantiated under the firmware rules in
// firmware/src/firmware_check.cpp).
#pragma once

#include <concepts>
#include <cstddef>
#include <cstdint>

#include "imptrack/hal/can.hpp"
#include "imptrack/hal/clock.hpp"
#include "imptrack/protocol/messages.hpp"

namespace imptrack::app {

enum class NodeMode : std::uint8_t { kLockstep, kSensorSync, kTimer, kSyncFrame };

constexpr const char* to_string(NodeMode m) noexcept {
  switch (m) {
    case NodeMode::kLockstep: return "lockstep";
    case NodeMode::kSensorSync: return "sensor";
    case NodeMode::kTimer: return "timer";
    case NodeMode::kSyncFrame: return "frame";
  }
  return "unknown";
}

// Which modes a Node is compiled with (a bitmask of node_mode_bit(m); all by default). An image
// that runs one mode only (the PIL's lockstep, a board's timer) leaves the others' code out.
constexpr std::uint8_t node_mode_bit(NodeMode m) noexcept {
  return static_cast<std::uint8_t>(1u << static_cast<unsigned>(m));
}
inline constexpr std::uint8_t kAllNodeModes = 0x0F;

struct NodeConfig {
  NodeMode mode = NodeMode::kLockstep;
  std::int64_t period_ns = 1'000'000;             // control period (sensor sync, timer)
  std::int64_t sensor_timeout_ns = 1'500'000;     // sensor sync: watchdog after the last SENSOR
  std::int64_t sync_timeout_ns = 500'000'000;     // sync frame: no SYNC this long = master lost
  std::int64_t idle_timeout_ns = 30'000'000'000;  // run(): end when no frame arrived this long
  std::int64_t duration_ns = 0;            // run(), sensor sync / timer: end after (0: never)
  std::uint32_t status_every = 100;        // cycles per STATUS heartbeat (0: none)
  std::int64_t max_wait_ns = 100'000'000;  // run(): longest blocking receive (stop latency)
};

// Why run() returned, or kRunning from an entry that keeps the node going.
enum class NodeExit : std::uint8_t { kRunning, kStopped, kIdle, kDuration, kBusGone };

// The run-time's own counters (the axis keeps its supervision counters, Axis::counters()).
struct NodeCounters {
  std::uint64_t cycles = 0;                 // control cycles run (with or without a sample)
  std::uint64_t cycles_without_sensor = 0;  // cycles that produced no COMMAND
  std::uint64_t send_errors = 0;            // port.send() failures (COMMAND or STATUS)
  std::uint64_t rx_errors = 0;              // port.receive() failures other than a timeout
  std::uint64_t error_frames = 0;           // CAN error frames received
  std::uint64_t overruns = 0;               // sensor sync: late cycles; timer: skipped deadlines
  std::uint64_t sync_errors = 0;            // sync frame: SYNC frames that failed to decode
  std::uint64_t sync_losses = 0;            // sync frame: times the SYNC master went away
};

// Copies one 8-byte payload between 4-byte aligned buffers as two word moves. GCC calls memcpy
// for 8 bytes on ARMv6-M even when it knows the alignment (about 50 instructions a call); the
// may_alias word type keeps the access defined for byte buffers.
using PayloadWord [[gnu::may_alias, gnu::aligned(4)]] = std::uint32_t;
inline void copy_payload(std::uint8_t* dst, const std::uint8_t* src) noexcept {
  auto* d = reinterpret_cast<PayloadWord*>(__builtin_assume_aligned(dst, 4));
  const auto* s = reinterpret_cast<const PayloadWord*>(__builtin_assume_aligned(src, 4));
  d[0] = s[0];
  d[1] = s[1];
}

template <class AxisT, hal::CanPort Port, hal::Clock ClockT, std::uint8_t kModes = kAllNodeModes>
class Node {
 public:
  [[nodiscard]] static constexpr bool has_mode(NodeMode m) noexcept {
    return (kModes & node_mode_bit(m)) != 0;
  }
  // A mode compiled in, every period and timeout > 0 (the timer grid divides by the period),
  // duration >= 0. With another configuration the entries do nothing useful.
  [[nodiscard]] static constexpr bool is_valid(const NodeConfig& c) noexcept {
    return has_mode(c.mode) && c.period_ns > 0 && c.sensor_timeout_ns > 0 &&
           c.sync_timeout_ns > 0 && c.idle_timeout_ns > 0 && c.duration_ns >= 0 &&
           c.max_wait_ns > 0;
  }

  constexpr Node(AxisT& axis, Port& port, ClockT& clock, const NodeConfig& cfg) noexcept
      : axis_(axis), port_(port), clock_(clock), cfg_(cfg) {}

  // Boot-up: the STATUS announcing the node (a lockstep or bus-paced plant starts its cycle only
  // after seeing it) and the first deadline of the mode, from now.
  void start() noexcept {
    last_rx_ns_ = clock_.monotonic_ns();
    last_wake_ns_ = last_rx_ns_;
    send_status();
    const std::int64_t now = clock_.monotonic_ns();
    if (is(NodeMode::kLockstep)) deadline_ns_ = now + cfg_.max_wait_ns;
    if (is(NodeMode::kSensorSync)) deadline_ns_ = now + cfg_.sensor_timeout_ns;
    if (is(NodeMode::kTimer)) deadline_ns_ = now + cfg_.period_ns;
    if (is(NodeMode::kSyncFrame)) deadline_ns_ = now + cfg_.sync_timeout_ns;
    heartbeat_left_ = cfg_.status_every;
    sync_lost_ = false;
    sync_seen_ = false;
  }

  // One received frame (port.receive() returned ok).
  NodeExit on_frame(const hal::CanFrame& f, const hal::RxInfo& info) noexcept {
    last_rx_ns_ = clock_.monotonic_ns();
    last_wake_ns_ = last_rx_ns_;
    if (f.error) {
      ++counters_.error_frames;
      return NodeExit::kRunning;
    }
    if (is(NodeMode::kLockstep)) {
      if (axis_.on_frame(f.id, f.data.data(), f.len, out_)) {
        send(protocol::CommandMsg::kId, out_);
        ++counters_.cycles;
        heartbeat();
      }
    } else if (is(NodeMode::kSensorSync)) {
      on_sensor_mode_frame(f, info);
    } else if (is(NodeMode::kTimer)) {
      axis_.receive(f.id, f.data.data(), f.len);  // the newest of each message counts
    } else if (is(NodeMode::kSyncFrame)) {
      on_sync_mode_frame(f);
    }
    return NodeExit::kRunning;
  }

  // port.receive() failed with something other than a timeout. The event-driven modes end when
  // the interface is gone; the timer keeps its schedule.
  NodeExit on_rx_error(const hal::Status& s) noexcept {
    ++counters_.rx_errors;
    if (is(NodeMode::kLockstep)) last_wake_ns_ = clock_.monotonic_ns();
    if (is(NodeMode::kTimer)) return NodeExit::kRunning;
    const bool gone = s.code == hal::Errc::kInterfaceDown || s.code == hal::Errc::kNotOpen;
    return gone ? NodeExit::kBusGone : NodeExit::kRunning;
  }

  // The clock passed next_deadline_ns() with nothing received: lockstep's idle STATUS, the
  // sensor watchdog's cycle on no new data, the timer's cycle, or the loss of the SYNC master.
  NodeExit on_timeout() noexcept {
    if (is(NodeMode::kLockstep)) {
      const std::int64_t now = clock_.monotonic_ns();
      last_wake_ns_ = now;
      if (now - last_rx_ns_ > cfg_.idle_timeout_ns) return NodeExit::kIdle;
      send_status();  // idle: keep announcing ourselves so a plant that starts later sees us
    } else if (is(NodeMode::kSensorSync)) {
      ++counters_.cycles;
      ++counters_.cycles_without_sensor;
      axis_.set_overruns(static_cast<std::uint32_t>(counters_.overruns));
      if (axis_.cycle(out_)) send(protocol::CommandMsg::kId, out_);
      heartbeat();
      deadline_ns_ += cfg_.period_ns;
    } else if (is(NodeMode::kTimer)) {
      return timer_cycle();
    } else if (is(NodeMode::kSyncFrame)) {
      // No SYNC for sync_timeout_ns: the time master is gone. Safe state, then a 10 Hz
      // heartbeat so a master that comes back sees this node.
      if (!sync_lost_ && sync_seen_) ++counters_.sync_losses;  // one that never started: no loss
      sync_lost_ = true;
      axis_.time_base_lost();
      send_status();
      deadline_ns_ = clock_.monotonic_ns() + kLostStatusPeriodNs;
    }
    return NodeExit::kRunning;
  }
  // When on_timeout() is due (monotonic ns). Timer mode arms its next deadline here: if the
  // cycle overran past it, every deadline already passed is skipped and counted in overruns,
  // and the next one in the future is returned (call it once before each wait).
  std::int64_t next_deadline_ns() noexcept {
    if (is(NodeMode::kLockstep)) return last_wake_ns_ + cfg_.max_wait_ns;
    if (is(NodeMode::kTimer)) {
      const std::int64_t now = clock_.monotonic_ns();
      if (now >= deadline_ns_) {
        const std::int64_t late = (now - deadline_ns_) / cfg_.period_ns + 1;
        deadline_ns_ += late * cfg_.period_ns;
        counters_.overruns += static_cast<std::uint64_t>(late);
      }
    }
    return deadline_ns_;
  }

  // Non-blocking: one zero-timeout receive, dispatched; with nothing received, on_timeout() if
  // its deadline has passed. Returns true when a frame, an error or a timeout was handled;
  // `exit` is what that entry returned (kRunning when nothing was handled).
  bool poll(NodeExit& exit) noexcept {
    exit = NodeExit::kRunning;
    const hal::Status s = port_.receive(rx_, rx_info_, 0);
    if (s.ok()) {
      exit = on_frame(rx_, rx_info_);
      return true;
    }
    if (s.code != hal::Errc::kTimeout) {
      exit = on_rx_error(s);
      return true;
    }
    if (clock_.monotonic_ns() < next_deadline_ns()) return false;
    exit = on_timeout();
    return true;
  }

  // Non-blocking: every frame the port already holds (zero-timeout receives until it has none),
  // without looking at the mode's deadline: what a caller does when its RX interrupt fired.
  NodeExit drain() noexcept {
    for (;;) {
      const hal::Status s = port_.receive(rx_, rx_info_, 0);
      if (s.code == hal::Errc::kTimeout) return NodeExit::kRunning;
      const NodeExit e = s.ok() ? on_frame(rx_, rx_info_) : on_rx_error(s);
      if (e != NodeExit::kRunning) return e;
    }
  }

  // Blocking: start(), then the mode's loop until stop() returns true, the bus has been silent
  // for idle_timeout_ns, duration_ns has passed (sensor sync, timer) or the interface is gone.
  template <class StopFn>
  requires std::invocable<StopFn&> NodeExit run(StopFn&& stop)
  noexcept {
    start();
    return serve(stop);
  }

  // The loop of run() on a node already started (a caller that reports readiness between the
  // boot-up STATUS and the first wait).
  template <class StopFn>
  requires std::invocable<StopFn&> NodeExit serve(StopFn&& stop)
  noexcept {
    const bool timed = cfg_.duration_ns > 0 && (is(NodeMode::kSensorSync) || is(NodeMode::kTimer));
    const std::int64_t end_ns = timed ? clock_.monotonic_ns() + cfg_.duration_ns : kNever;
    if (is(NodeMode::kTimer)) {
      for (;;) {
        if (stop()) return NodeExit::kStopped;
        if (clock_.monotonic_ns() >= end_ns) return NodeExit::kDuration;
        (void)clock_.sleep_until(next_deadline_ns());
        const NodeExit e = on_timeout();
        if (e != NodeExit::kRunning) return e;
      }
    }
    for (;;) {
      if (stop()) return NodeExit::kStopped;
      if (is(NodeMode::kSensorSync) && clock_.monotonic_ns() >= end_ns) {
        return NodeExit::kDuration;
      }
      // Lockstep looks at the idle time only when the bus has been silent for a whole wait.
      if (!is(NodeMode::kLockstep) && idle_expired()) return NodeExit::kIdle;
      std::int64_t deadline = 0;
      std::int64_t wait = cfg_.max_wait_ns;
      if (!is(NodeMode::kLockstep)) {
        deadline = next_deadline_ns();
        const std::int64_t left = deadline - clock_.monotonic_ns();
        wait = left < 0 ? 0 : (left < wait ? left : wait);
      }
      const hal::Status s = port_.receive(rx_, rx_info_, wait);
      NodeExit e = NodeExit::kRunning;
      if (s.code == hal::Errc::kTimeout) {
        // A wait cut short to see stop() is no timeout of the mode.
        if (!is(NodeMode::kLockstep) && clock_.monotonic_ns() < deadline) continue;
        e = on_timeout();
      } else if (!s.ok()) {
        e = on_rx_error(s);
      } else {
        e = on_frame(rx_, rx_info_);
      }
      if (e != NodeExit::kRunning) return e;
    }
  }

  [[nodiscard]] bool idle_expired() const noexcept {
    return clock_.monotonic_ns() - last_rx_ns_ > cfg_.idle_timeout_ns;
  }
  [[nodiscard]] constexpr const NodeCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] constexpr const NodeConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] constexpr AxisT& axis() noexcept { return axis_; }
  [[nodiscard]] constexpr const AxisT& axis() const noexcept { return axis_; }

 private:
  static constexpr std::int64_t kNever = INT64_MAX;
  static constexpr std::int64_t kLostStatusPeriodNs = 100'000'000;  // 10 Hz while SYNC is lost

  // The configured mode, when it is compiled in (a constant false otherwise: its code goes).
  [[nodiscard]] constexpr bool is(NodeMode m) const noexcept {
    return has_mode(m) && cfg_.mode == m;
  }

  void on_sensor_mode_frame(const hal::CanFrame& f, const hal::RxInfo& info) noexcept {
    if (f.id != protocol::SensorMsg::kId) {
      axis_.receive(f.id, f.data.data(), f.len);
      return;
    }
    // A cycle starting more than a period after its sample arrived has overrun its slot.
    if (info.has_timestamp && clock_.realtime_ns() - info.timestamp_ns > cfg_.period_ns) {
      ++counters_.overruns;
    }
    ++counters_.cycles;
    axis_.set_overruns(static_cast<std::uint32_t>(counters_.overruns));
    if (axis_.on_frame(f.id, f.data.data(), f.len, out_)) {
      send(protocol::CommandMsg::kId, out_);
    } else {
      ++counters_.cycles_without_sensor;  // a SENSOR that gave no usable sample (CRC, ...)
    }
    heartbeat();
    deadline_ns_ = last_rx_ns_ + cfg_.sensor_timeout_ns;
  }

  void on_sync_mode_frame(const hal::CanFrame& f) noexcept {
    if (f.id != protocol::SyncMsg::kId) {
      axis_.receive(f.id, f.data.data(), f.len);  // REFERENCE / SENSOR count in the next SYNC
      return;
    }
    protocol::SyncMsg y;
    if (protocol::decode(f.data.data(), f.len, y) != protocol::DecodeError::kOk) {
      ++counters_.sync_errors;  // counted and dropped: no cycle on a corrupted trigger
      return;
    }
    sync_lost_ = false;
    sync_seen_ = true;
    deadline_ns_ = last_rx_ns_ + cfg_.sync_timeout_ns;
    ++counters_.cycles;
    if (axis_.cycle_on_sync(y.counter, out_)) {
      send(protocol::CommandMsg::kId, out_);
    } else {
      ++counters_.cycles_without_sensor;
    }
    send_status();  // closes the cycle: the master's pace
  }

  // The timer's deadline has come: drain the queue (the newest SENSOR and REFERENCE of this
  // period count), run the cycle, then end if the bus has been silent too long.
  NodeExit timer_cycle() noexcept {
    deadline_ns_ += cfg_.period_ns;
    for (;;) {
      const hal::Status s = port_.receive(rx_, rx_info_, 0);
      if (s.code == hal::Errc::kTimeout) break;
      if (!s.ok()) {
        (void)on_rx_error(s);
        break;
      }
      (void)on_frame(rx_, rx_info_);
    }
    ++counters_.cycles;
    axis_.set_overruns(static_cast<std::uint32_t>(counters_.overruns));
    if (axis_.cycle(out_)) {
      send(protocol::CommandMsg::kId, out_);
    } else {
      ++counters_.cycles_without_sensor;
    }
    heartbeat();
    return idle_expired() ? NodeExit::kIdle : NodeExit::kRunning;
  }

  // A STATUS every status_every cycles (a countdown: no 64-bit modulo on a core without a
  // divider).
  void heartbeat() noexcept {
    if (cfg_.status_every == 0) return;
    if (--heartbeat_left_ != 0) return;
    heartbeat_left_ = cfg_.status_every;
    send_status();
  }

  void send_status() noexcept {
    alignas(4) protocol::Payload st{};
    axis_.make_status(st);
    send(protocol::StatusMsg::kId, st);
  }

  // The payloads are 4-byte aligned (out_, the STATUS buffer) like CanFrame::data.
  void send(std::uint32_t id, const protocol::Payload& p) noexcept {
    static_assert(offsetof(hal::CanFrame, data) % 4 == 0 && alignof(hal::CanFrame) >= 4);
    tx_.id = id;
    tx_.len = static_cast<std::uint8_t>(protocol::kFrameLen);
    copy_payload(tx_.data.data(), p);
    if (!port_.send(tx_).ok()) ++counters_.send_errors;
  }

  AxisT& axis_;
  Port& port_;
  ClockT& clock_;
  NodeConfig cfg_;
  NodeCounters counters_{};
  // Frame buffers live in the node, not on the stack of each call: no zeroing per frame, and a
  // smaller cycle stack.
  hal::CanFrame rx_{};
  hal::RxInfo rx_info_{};
  hal::CanFrame tx_{};
  alignas(4) protocol::Payload out_{};
  std::int64_t last_rx_ns_ = 0;    // the last frame received (idle timeout)
  std::int64_t last_wake_ns_ = 0;  // lockstep: the last return from a receive
  std::int64_t deadline_ns_ = 0;   // the mode's next timeout (watchdog, timer deadline)
  std::uint32_t heartbeat_left_ = 0;
  bool sync_lost_ = false;
  bool sync_seen_ = false;
};

}  // namespace imptrack::app
