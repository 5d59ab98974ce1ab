// Fake CAN bus for unit tests only: see imptrack/hal/fake_can.hpp.
#include "imptrack/hal/fake_can.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace imptrack::hal::fake {

FakeCanBus::~FakeCanBus() {
  // Ports outliving their bus become closed ports.
  for (FakeCanPort* p : ports_) p->bus_ = nullptr;
}

void FakeCanBus::attach(FakeCanPort* p) {
  p->id_ = next_port_id_++;
  ports_.push_back(p);
}

void FakeCanBus::detach(FakeCanPort* p) {
  ports_.erase(std::remove(ports_.begin(), ports_.end(), p), ports_.end());
}

void FakeCanBus::fail_next_sends(unsigned count, int errno_value) {
  pending_failures_ = count;
  failure_errno_ = errno_value;
}

void FakeCanBus::set_up(bool up) {
  if (up_ && !up) {
    for (FakeCanPort* p : ports_) p->down_pending_ = true;
  }
  up_ = up;
}

void FakeCanBus::inject(const CanFrame& frame) {
  if (!up_) return;
  log_.push_back({now_ns_, -1, frame});
  for (FakeCanPort* p : ports_) p->deliver(frame, now_ns_, capacity_);
}

Status FakeCanBus::transmit(FakeCanPort* from, const CanFrame& frame, unsigned& attempts_used) {
  if (!up_) return {Errc::kInterfaceDown, ENETDOWN, "write"};
  if (pending_failures_ > 0) {
    --pending_failures_;
    ++attempts_used;
    return {Errc::kBufferFull, failure_errno_, "write"};
  }
  log_.push_back({now_ns_, from->id_, frame});
  for (FakeCanPort* p : ports_) {
    if (p != from || p->receive_own_) p->deliver(frame, now_ns_, capacity_);
  }
  return Status::success();
}

Status FakeCanPort::open(FakeCanBus& bus, const CanConfig& cfg) {
  close();
  if (cfg.interface == nullptr || cfg.filter_count > kMaxFilters ||
      (cfg.filter_count > 0 && cfg.filters == nullptr)) {
    return {Errc::kInvalidArgument, EINVAL, "open"};
  }
  if (bus.name() != cfg.interface) return {Errc::kNoSuchInterface, ENODEV, "ioctl(SIOCGIFINDEX)"};
  if (cfg.require_up && !bus.is_up())
    return {Errc::kInterfaceDown, ENETDOWN, "ioctl(SIOCGIFFLAGS)"};
  std::copy(cfg.filters, cfg.filters + cfg.filter_count, filters_);
  filter_count_ = cfg.filter_count;
  error_mask_ = cfg.error_mask & can_err::kAll;
  receive_own_ = cfg.receive_own;
  send_retries_ = cfg.send_retries;
  stats_ = CanStats{};
  drops_ = 0;
  down_pending_ = false;
  queue_.clear();
  bus_ = &bus;
  bus.attach(this);
  return Status::success();
}

void FakeCanPort::close() {
  if (bus_ != nullptr) bus_->detach(this);
  bus_ = nullptr;
  queue_.clear();
}

bool FakeCanPort::accepts(const CanFrame& f) const {
  if (f.error) return (f.id & error_mask_) != 0;
  if (filter_count_ == 0) return true;
  for (std::size_t i = 0; i < filter_count_; ++i) {
    if (filter_matches(filters_[i], f)) return true;
  }
  return false;
}

void FakeCanPort::deliver(const CanFrame& f, std::int64_t t, std::size_t capacity) {
  if (!accepts(f)) return;
  if (queue_.size() >= capacity) {
    ++drops_;
    return;
  }
  queue_.push_back({f, t, drops_});
}

Status FakeCanPort::send(const CanFrame& frame) {
  if (bus_ == nullptr) return {Errc::kNotOpen, EBADF, "send"};
  if (!is_valid_tx(frame)) return {Errc::kInvalidArgument, EINVAL, "send: invalid frame"};
  unsigned failures = 0;
  for (;;) {
    const Status s = bus_->transmit(this, frame, failures);
    if (s.ok()) {
      ++stats_.tx_frames;
      return s;
    }
    if (s.code == Errc::kInterfaceDown) {
      ++stats_.rx_interface_down;
      return s;
    }
    // A send failure: the first attempt plus send_retries retries, as in SocketCanPort.
    if (failures > send_retries_) {
      ++stats_.tx_failed;
      return s;
    }
    ++stats_.tx_retries;
  }
}

Status FakeCanPort::receive(CanFrame& frame, RxInfo& info, std::int64_t /*timeout_ns*/) {
  if (bus_ == nullptr) return {Errc::kNotOpen, EBADF, "receive"};
  if (down_pending_) {
    down_pending_ = false;
    ++stats_.rx_interface_down;
    return {Errc::kInterfaceDown, ENETDOWN, "recvmsg"};
  }
  if (queue_.empty()) return {Errc::kTimeout, 0, "ppoll"};
  const Queued q = queue_.front();
  queue_.pop_front();
  frame = q.frame;
  info = RxInfo{};
  info.timestamp_ns = q.t;
  info.has_timestamp = true;
  info.kernel_drops = q.drops;
  info.has_drop_count = true;
  stats_.rx_kernel_drops = q.drops;
  if (frame.error) {
    ++stats_.rx_error_frames;
  } else {
    ++stats_.rx_frames;
  }
  return Status::success();
}

}  // namespace imptrack::hal::fake
