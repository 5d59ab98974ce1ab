// BOARD PORT SKELETON: the one file to fill in for a microcontroller's CAN peripheral and timer.
//
// It compiles as it is (the cross builds link it into imptrack_board_<target>.elf, so it stays
// valid against the HAL's concepts), but it drives no hardware: every place that touches the
// MCU is marked `BOARD:` and says what has to go there. board_main.cpp runs the firmware's
// run-time (imptrack/app/node.hpp) on these two classes; nothing else needs to change.
//
//   BoardCanPort  a hal::CanPort over the CAN controller: bit timing, acceptance filters, the RX
//                 interrupt filling a queue, the TX mailbox;
//   BoardClock    a hal::Clock over a free-running timer (monotonic time) and the cycle timer
//                 (sleep_until: wait for the compare match, sleeping in WFI).
//
// Execution context: the two interrupt handlers (on_rx_interrupt, on_timer_interrupt) only move
// data (a frame into the queue, a tick into a counter); the Node runs in thread mode in main()
// and is the only caller of receive(), send() and sleep_until(). The RX queue is single-producer
// (the ISR) / single-consumer (thread mode), lock-free on 32-bit loads and stores, which every
// Cortex-M does atomically (no read-modify-write on shared data: ARMv6-M has no LDREX/STREX).
//
// The protocol (firmware/protocol/imptrack.dbc): classic CAN, 11-bit identifiers, 8-byte
// frames, 1 Mbit/s (500 kbit/s cannot carry the 1 kHz frame set, see tools/timing/README.md).
//   receive  SYNC 0x070 (bus-paced mode only), REFERENCE 0x071, SENSOR 0x101
//   send     COMMAND 0x180 (one per cycle), STATUS 0x6F0 (boot-up, heartbeat)
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>

#include "imptrack/hal/can.hpp"
#include "imptrack/hal/clock.hpp"
#include "imptrack/protocol/messages.hpp"

namespace imptrack::board {

// The identifiers the node listens to (the acceptance filters below pass exactly these).
inline constexpr std::uint32_t kRxIds[] = {protocol::SyncMsg::kId, protocol::ReferenceMsg::kId,
                                           protocol::SensorMsg::kId};

class BoardClock {
 public:
  // BOARD: start a free-running timer clocked from the peripheral clock (e.g. a 32-bit general-
  // purpose timer at 1 MHz or faster), and the cycle timer's compare unit (or SysTick). Call
  // once from main() before the node starts.
  void init() noexcept {
    ticks_.store(0, std::memory_order_relaxed);
    // BOARD: timer prescaler = f_timer / kTickHz - 1, auto-reload = max, enable, and enable the
    //        compare interrupt of the cycle timer in the NVIC (its handler calls
    //        on_timer_interrupt()). Add the handler to the vector table in startup.cpp.
  }

  // CLOCK_MONOTONIC of the board: never jumps. BOARD: read the free-running counter and extend
  // it to 64 bits (count its overflows in the timer interrupt); here the tick counter alone.
  std::int64_t monotonic_ns() const noexcept {
    return static_cast<std::int64_t>(ticks_.load(std::memory_order_relaxed)) * kNsPerTick;
  }

  // The clock of the receive timestamps (RxInfo::timestamp_ns). BOARD: if the CAN peripheral
  // timestamps frames with its own counter, convert to this time base in on_rx_interrupt();
  // with timestamps taken from monotonic_ns(), realtime is monotonic.
  std::int64_t realtime_ns() const noexcept { return monotonic_ns(); }

  // Blocks until monotonic_ns() >= deadline_ns, sleeping between interrupts.
  // BOARD: program the cycle timer's compare register for deadline_ns (absolute, so the period
  //        does not drift with the time a cycle takes) before sleeping.
  hal::Status sleep_until(std::int64_t deadline_ns) noexcept {
    while (monotonic_ns() < deadline_ns) wait_for_interrupt();
    return hal::Status::success();
  }

  // BOARD: call from the cycle timer's interrupt handler (one tick per kNsPerTick).
  void on_timer_interrupt() noexcept {
    ticks_.store(ticks_.load(std::memory_order_relaxed) + 1u, std::memory_order_release);
  }

  static void wait_for_interrupt() noexcept {
#if defined(__arm__)
    asm volatile("wfi" ::: "memory");
#endif
  }

  // BOARD: the tick of the time base. 1 us here; the control period (1 ms at 1 kHz) must be a
  // whole number of ticks.
  static constexpr std::int64_t kNsPerTick = 1000;

 private:
  std::atomic<std::uint32_t> ticks_{0};
};
static_assert(hal::Clock<BoardClock>);

class BoardCanPort {
 public:
  // The clock gives receive() its timeouts and on_rx_interrupt() its timestamps.
  explicit constexpr BoardCanPort(const BoardClock& clock) noexcept : clock_(&clock) {}

  // Sets up the controller; returns a failure the caller turns into the safe state.
  hal::Status open() noexcept {
    // BOARD: enable the CAN peripheral's clock and its pins (RX/TX alternate functions), and
    //        leave the controller in initialisation mode while configuring it.
    // BOARD: bit timing for 1 Mbit/s from the peripheral clock: prescaler, time segments
    //        (sample point about 75-87.5 %, e.g. 1 + 13 + 2 time quanta at 16 MHz), SJW = 1..4.
    //        Classic CAN, automatic retransmission on, automatic bus-off recovery on.
    // BOARD: acceptance filters: exact 11-bit matches for kRxIds (SYNC 0x070, REFERENCE 0x071,
    //        SENSOR 0x101) into an RX FIFO; everything else rejected in hardware, so a busy
    //        bus costs this node no interrupts.
    // BOARD: TX mailboxes: COMMAND 0x180 and STATUS 0x6F0; with several mailboxes, transmit by
    //        identifier priority, so a queued STATUS never delays a COMMAND.
    // BOARD: enable the RX FIFO interrupt (its handler calls on_rx_interrupt()) and the error /
    //        bus-off interrupt (count it, report an error frame); leave initialisation mode and
    //        wait for the controller to synchronise to the bus.
    open_ = true;
    return hal::Status::success();
  }

  // Queues a frame for transmission; never blocks in the cycle.
  hal::Status send(const hal::CanFrame& f) noexcept {
    if (!open_) return {hal::Errc::kNotOpen, 0, "send"};
    if (!hal::is_valid_tx(f)) return {hal::Errc::kInvalidArgument, 0, "send"};
    // BOARD: find a free TX mailbox; none free: ++stats_.tx_failed and return kBufferFull (the
    //        node counts a send error; the next cycle sends a fresh COMMAND). Otherwise write
    //        the identifier (standard, data frame), DLC f.len and the data bytes, and request
    //        transmission.
    ++stats_.tx_frames;
    return hal::Status::success();
  }

  // Takes the oldest received frame; with none, waits up to timeout_ns (< 0: forever, 0: poll)
  // sleeping in WFI, so the RX interrupt wakes it.
  hal::Status receive(hal::CanFrame& f, hal::RxInfo& info, std::int64_t timeout_ns) noexcept {
    if (!open_) return {hal::Errc::kNotOpen, 0, "receive"};
    const std::int64_t deadline = timeout_ns < 0 ? INT64_MAX : clock_->monotonic_ns() + timeout_ns;
    for (;;) {
      const std::uint32_t head = head_.load(std::memory_order_acquire);
      const std::uint32_t tail = tail_.load(std::memory_order_relaxed);
      if (head != tail) {
        const Slot& s = ring_[tail % kRing];
        f = s.frame;
        info = hal::RxInfo{};
        info.timestamp_ns = s.timestamp_ns;
        info.has_timestamp = true;
        info.kernel_drops = drops_.load(std::memory_order_relaxed);
        info.has_drop_count = true;
        tail_.store(tail + 1u, std::memory_order_release);
        if (f.error) {
          ++stats_.rx_error_frames;
        } else {
          ++stats_.rx_frames;
        }
        return hal::Status::success();
      }
      if (timeout_ns == 0 || clock_->monotonic_ns() >= deadline) {
        return {hal::Errc::kTimeout, 0, "receive"};
      }
      BoardClock::wait_for_interrupt();
    }
  }

  // BOARD: call from the CAN RX FIFO interrupt with each received frame (read the FIFO's
  // identifier, DLC and data registers into a CanFrame, then release the FIFO entry). The
  // receive timestamp is taken here, as close to the reception as the hardware allows.
  void on_rx_interrupt(const hal::CanFrame& f) noexcept {
    const std::uint32_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_.load(std::memory_order_acquire) >= kRing) {
      drops_.store(drops_.load(std::memory_order_relaxed) + 1u, std::memory_order_relaxed);
      return;  // queue full: the frame is lost and counted (like SO_RXQ_OVFL)
    }
    Slot& s = ring_[head % kRing];
    s.frame = f;
    s.timestamp_ns = clock_->realtime_ns();
    head_.store(head + 1u, std::memory_order_release);
  }

  const hal::CanStats& stats() const noexcept {
    stats_.rx_kernel_drops = drops_.load(std::memory_order_relaxed);
    return stats_;
  }
  bool is_open() const noexcept { return open_; }

 private:
  struct Slot {
    hal::CanFrame frame;
    std::int64_t timestamp_ns;
  };
  // A power of two: index arithmetic wraps with the 32-bit counters. 16 frames cover more than
  // five 1 kHz cycles of the three received messages.
  static constexpr std::uint32_t kRing = 16;

  const BoardClock* clock_;
  Slot ring_[kRing]{};
  std::atomic<std::uint32_t> head_{0};  // written by the ISR only
  std::atomic<std::uint32_t> tail_{0};  // written by thread mode only
  std::atomic<std::uint32_t> drops_{0};
  mutable hal::CanStats stats_{};
  bool open_ = false;
};
static_assert(hal::CanPort<BoardCanPort>);

}  // namespace imptrack::board
