// The bus path of the PIL: a hal::CanPort and a hal::Clock over recorded cycles, so the
// firmware's run-time (imptrack/app/node.hpp, lockstep mode) runs on the MCU image exactly as in
// the SIL, fed by a file instead of a CAN controller. Shared by the image
// (pil/semihosting_can_port.hpp adds the file I/O) and the host reference
// (tests/pil/pil_host.cpp), so both execute the same source.
//
//   RecordCanPort  load(in, out) stages one input record's REFERENCE(k) and SENSOR(k) frames,
//                  which receive() then returns in that order (then kTimeout); a COMMAND frame
//                  sent is copied into out.command_frame (all zero when the cycle sent none);
//                  STATUS frames are counted and dropped (the PIL records have no field for
//                  them).
//   RecordClock    the plant time of the records: advanced by the caller, one period per
//                  record; sleep_until() moves it to the deadline (lockstep never sleeps).
//
// Freestanding: no heap, no exceptions, no RTTI.
#pragma once

#include <cstddef>
#include <cstdint>

#include "imptrack/app/node.hpp"
#include "imptrack/hal/can.hpp"
#include "imptrack/hal/clock.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/targets/pil_format.hpp"

namespace imptrack::targets {

template <std::size_t N>
class RecordCanPort {
 public:
  // Before the cycle (outside the instruction count): the frames of `in`, the COMMAND into `out`.
  void load(const pil::InputRecord<N>& in, pil::OutputRecord& out) noexcept {
    static_assert(offsetof(pil::InputRecord<N>, reference_frame) % 4 == 0 &&
                  offsetof(pil::InputRecord<N>, sensor_frame) % 4 == 0 &&
                  offsetof(pil::OutputRecord, command_frame) % 4 == 0);
    in_ = &in;
    out_ = &out;
    next_ = 0;
    for (auto& b : out.command_frame) b = 0;  // a rejected frame yields no command: all zero
  }

  hal::Status receive(hal::CanFrame& f, hal::RxInfo& info, std::int64_t /*timeout_ns*/) noexcept {
    if (in_ == nullptr || next_ >= 2) return {hal::Errc::kTimeout, 0, "receive"};
    const bool ref = next_ == 0;
    ++next_;
    // The record's frames are 4-byte aligned like CanFrame::data: two word moves each.
    const std::uint8_t* src = ref ? in_->reference_frame : in_->sensor_frame;
    f.id = ref ? protocol::ReferenceMsg::kId : protocol::SensorMsg::kId;
    f.extended = false;
    f.rtr = false;
    f.error = false;
    f.len = static_cast<std::uint8_t>(protocol::kFrameLen);
    app::copy_payload(f.data.data(), src);
    info.has_timestamp = false;  // no receive timestamp: lockstep does not look at one
    info.has_drop_count = false;
    ++stats_.rx_frames;
    return hal::Status::success();
  }

  hal::Status send(const hal::CanFrame& f) noexcept {
    ++stats_.tx_frames;
    if (f.id == protocol::CommandMsg::kId && out_ != nullptr) {
      app::copy_payload(out_->command_frame, f.data.data());
    } else if (f.id == protocol::StatusMsg::kId) {
      ++status_frames_;
    }
    return hal::Status::success();
  }

  const hal::CanStats& stats() const noexcept { return stats_; }
  bool is_open() const noexcept { return true; }
  std::uint32_t status_frames() const noexcept { return status_frames_; }

 private:
  const pil::InputRecord<N>* in_ = nullptr;
  pil::OutputRecord* out_ = nullptr;
  std::uint32_t next_ = 0;
  std::uint32_t status_frames_ = 0;
  hal::CanStats stats_{};
};

class RecordClock {
 public:
  std::int64_t monotonic_ns() const noexcept { return now_ns_; }
  std::int64_t realtime_ns() const noexcept { return now_ns_; }
  hal::Status sleep_until(std::int64_t deadline_ns) noexcept {
    if (deadline_ns > now_ns_) now_ns_ = deadline_ns;
    return hal::Status::success();
  }
  void advance_ns(std::int64_t dt) noexcept { now_ns_ += dt; }

 private:
  std::int64_t now_ns_ = 0;
};

static_assert(hal::CanPort<RecordCanPort<3>>);
static_assert(hal::Clock<RecordClock>);

// The run-time's configuration on the bus path of the PIL: lockstep (one COMMAND per SENSOR, the
// only mode compiled into the image), and no STATUS heartbeat, so the "full cycle" instruction
// count measures the control cycle alone (a STATUS every 100 cycles would add its encode to one
// cycle in a hundred).
inline constexpr std::int64_t kRecordPeriodNs = 1'000'000;  // one record per control period
inline constexpr std::uint8_t kPilNodeModes = app::node_mode_bit(app::NodeMode::kLockstep);
inline constexpr app::NodeConfig kPilNodeConfig = [] {
  app::NodeConfig c;
  c.mode = app::NodeMode::kLockstep;
  c.period_ns = kRecordPeriodNs;
  c.status_every = 0;
  return c;
}();

}  // namespace imptrack::targets
