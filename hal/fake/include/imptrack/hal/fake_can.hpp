// FAKE CAN BUS FOR UNIT TESTS ONLY (library imptrack::hal_fake, host builds only).
//
// An in-process bus with the semantics of the SocketCAN backend where a unit test can observe
// them, so code generic over hal::CanPort can be tested without a kernel CAN:
//   * a frame sent on one port is delivered to every other open port on the bus (and to the
//     sender too with CanConfig::receive_own), through each port's acceptance filters;
//   * each port has a bounded receive queue; a frame that does not fit is dropped and counted
//     in the port's drop counter, reported in RxInfo::kernel_drops like SO_RXQ_OVFL;
//   * receive timestamps come from the bus's manual clock (set_time_ns / advance_ns), so tests
//     are deterministic; every frame on the bus is also appended to log(), like candump;
//   * error frames can be injected and reach ports whose error_mask selects their class;
//   * send failures (ENOBUFS/EAGAIN) can be injected and go through the same bounded retry
//     accounting as SocketCanPort (no real waiting);
//   * the bus can be set down and up (kInterfaceDown once on receive, on every send meanwhile).
// It is single-threaded and never waits: receive() on an empty queue returns kTimeout at once,
// whatever the timeout. Not for production, the SIL or anything timing-related.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <string>
#include <utility>
#include <vector>

#include "imptrack/hal/can.hpp"

namespace imptrack::hal::fake {

class FakeCanPort;

struct LoggedFrame {
  std::int64_t timestamp_ns;
  int sender;  // port id, -1 for an injected frame
  CanFrame frame;
};

class FakeCanBus {
 public:
  explicit FakeCanBus(std::string name = "vcan0", std::size_t rx_queue_capacity = 64)
      : name_(std::move(name)), capacity_(rx_queue_capacity) {}
  ~FakeCanBus();
  FakeCanBus(const FakeCanBus&) = delete;
  FakeCanBus& operator=(const FakeCanBus&) = delete;

  const std::string& name() const { return name_; }

  // The manual clock used for receive timestamps and the log.
  void set_time_ns(std::int64_t t) { now_ns_ = t; }
  void advance_ns(std::int64_t dt) { now_ns_ += dt; }
  std::int64_t time_ns() const { return now_ns_; }

  // Delivers a frame as if it came from another node on the wire (to every open port).
  // An error frame (frame.error) reaches the ports whose error_mask has a bit of frame.id.
  void inject(const CanFrame& frame);

  // The next `count` send attempts on any port fail with errno_value (ENOBUFS or EAGAIN).
  void fail_next_sends(unsigned count, int errno_value);

  // Interface state: down makes sends fail with kInterfaceDown and every open port report
  // kInterfaceDown once on its next receive; frames are not delivered while down.
  void set_up(bool up);
  bool is_up() const { return up_; }

  const std::vector<LoggedFrame>& log() const { return log_; }
  void clear_log() { log_.clear(); }

 private:
  friend class FakeCanPort;
  void attach(FakeCanPort* p);
  void detach(FakeCanPort* p);
  Status transmit(FakeCanPort* from, const CanFrame& frame, unsigned& attempts_used);

  std::string name_;
  std::size_t capacity_;
  std::int64_t now_ns_ = 0;
  bool up_ = true;
  unsigned pending_failures_ = 0;
  int failure_errno_ = 0;
  int next_port_id_ = 0;
  std::vector<FakeCanPort*> ports_;
  std::vector<LoggedFrame> log_;
};

class FakeCanPort {
 public:
  FakeCanPort() = default;
  ~FakeCanPort() { close(); }
  FakeCanPort(const FakeCanPort&) = delete;
  FakeCanPort& operator=(const FakeCanPort&) = delete;

  // cfg.interface must equal bus.name() (else kNoSuchInterface); kInterfaceDown if the bus is
  // down and cfg.require_up. Filters, error_mask, receive_own and send_retries are honoured;
  // loopback, buffer sizes and send_retry_wait_ns are ignored.
  Status open(FakeCanBus& bus, const CanConfig& cfg);
  void close();

  Status send(const CanFrame& frame);
  Status receive(CanFrame& frame, RxInfo& info, std::int64_t timeout_ns);

  bool is_open() const { return bus_ != nullptr; }
  int id() const { return id_; }
  std::size_t queued() const { return queue_.size(); }
  const CanStats& stats() const { return stats_; }

 private:
  friend class FakeCanBus;
  bool accepts(const CanFrame& f) const;
  void deliver(const CanFrame& f, std::int64_t t, std::size_t capacity);

  struct Queued {
    CanFrame frame;
    std::int64_t t;
    std::uint32_t drops;
  };
  FakeCanBus* bus_ = nullptr;
  int id_ = -1;
  CanFilter filters_[kMaxFilters]{};
  std::size_t filter_count_ = 0;
  std::uint32_t error_mask_ = 0;
  bool receive_own_ = false;
  unsigned send_retries_ = 0;
  bool down_pending_ = false;
  std::uint32_t drops_ = 0;
  std::deque<Queued> queue_;
  CanStats stats_{};
};

static_assert(CanPort<FakeCanPort>);

}  // namespace imptrack::hal::fake
