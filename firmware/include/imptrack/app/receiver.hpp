// Receiver stage of the axis application: decode and E2E check of one periodic message type
// (one instance for SENSOR, one for REFERENCE).
//
//   receive()  any time a frame with the message's ID arrives: length + CRC decode (SENSOR in the
//              sensor layout given at construction, the hydraulic one by default); the newest
//              frame of the period is the pending one (a frame that decoded is also kept as the
//              latest message, a corrupted one only marks the period as CRC_ERROR).
//   check()    once per control cycle: the E2E check of the pending frame, or NO_NEW_DATA
//              (imptrack/protocol/e2e.hpp: alive counter and the NODATA/INIT/VALID/INVALID
//              window), then the pending frame is consumed.
//
// What a receiver keeps besides the latest message depends on what the cycle needs of it:
//   Keep::kLostSamples  the number of frames lost before the latest one (OK_SOME_LOST and
//                       WRONG_SEQUENCE): SENSOR, whose rate-of-change check scales with it;
//   Keep::kLastGood     the message accepted at the last cycle whose newest frame decoded, held
//                       until the next such cycle: REFERENCE, whose set-point and EnableRequest
//                       stay in force across periods without one.
// Each does only its own bookkeeping: the cycle is counted in instructions on the Cortex-M0+
// (tests/pil).
//
// Execution context: receive() in the receive path, check() in the control task (the same task
// in every port of the axis); no allocation, bounded time.
#pragma once

#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "imptrack/protocol/e2e.hpp"
#include "imptrack/protocol/messages.hpp"

namespace imptrack::app {

enum class Keep : std::uint8_t { kLostSamples, kLastGood };

// The E2E results that carry a new sample to use (the counter advanced; after WRONG_SEQUENCE
// the sample is new but its sequence is not, see the supervisor).
[[nodiscard]] constexpr bool is_new_sample(protocol::E2ECheck c) noexcept {
  using protocol::E2ECheck;
  return c == E2ECheck::kOk || c == E2ECheck::kOkSomeLost || c == E2ECheck::kWrongSequence;
}

// A frame arrived this cycle and decoded (new, repeated or out of sequence).
[[nodiscard]] constexpr bool arrived_intact(protocol::E2ECheck c) noexcept {
  using protocol::E2ECheck;
  return c != E2ECheck::kCrcError && c != E2ECheck::kNoNewData;
}

// Field by field: a struct copy is a 9-byte memcpy call on ARMv6-M (~60 instructions).
constexpr void copy_fields(const protocol::ReferenceMsg& from,
                           protocol::ReferenceMsg& to) noexcept {
  static_assert(sizeof(protocol::ReferenceMsg) == 12,
                "a field was added to ReferenceMsg: copy it here");
  to.counter = from.counter;
  to.position_ref = from.position_ref;
  to.enable_request = from.enable_request;
}

template <typename Msg, Keep kKeep>
class Receiver {
 public:
  static constexpr bool kIsSensor = std::is_same_v<Msg, protocol::SensorMsg>;

  constexpr explicit Receiver(const protocol::E2EConfig& cfg) noexcept : e2e_(cfg) {}
  // SENSOR: decoded in `layout` (the running parameter set's).
  constexpr Receiver(const protocol::E2EConfig& cfg, const protocol::SensorLayout& layout) noexcept
      requires(kIsSensor)
      : e2e_(cfg), layout_(&layout) {}

  // One frame with this message's ID. Returns its decode result (the caller counts errors).
  constexpr protocol::DecodeError receive(const std::uint8_t* data, std::size_t len) noexcept {
    pending_ = true;
    Msg m;
    if constexpr (kIsSensor) {
      decode_ = protocol::decode(data, len, *layout_, m);
    } else {
      decode_ = protocol::decode(data, len, m);
    }
    if (decode_ == protocol::DecodeError::kOk) latest_ = m;
    return decode_;
  }

  // One control cycle: the E2E result of what arrived since the last check.
  constexpr protocol::E2ECheck check() noexcept {
    using protocol::E2ECheck;
    const E2ECheck r = e2e_.check(pending_, decode_, latest_.counter);
    pending_ = false;
    if constexpr (kKeep == Keep::kLostSamples) {
      if (r == E2ECheck::kOkSomeLost || r == E2ECheck::kWrongSequence) {
        const unsigned now = latest_.counter, before = last_counter_;
        lost_ = static_cast<std::uint8_t>((now + protocol::kCounterModulo - before - 1u) %
                                          protocol::kCounterModulo);
      }
      // The counter the next gap is measured from: the newest frame that decoded (unchanged
      // when nothing decoded since, so repeating this without a frame is harmless).
      if (decode_ == protocol::DecodeError::kOk) last_counter_ = latest_.counter;
    } else {
      if (arrived_intact(r)) {
        copy_fields(latest_, held_);
        has_held_ = true;
      }
    }
    return r;
  }

  // The newest frame that decoded (the sample of this cycle when check() returned a new one).
  [[nodiscard]] constexpr const Msg& latest() const noexcept { return latest_; }
  [[nodiscard]] constexpr bool valid() const noexcept { return e2e_.valid(); }
  [[nodiscard]] constexpr protocol::E2EState state() const noexcept { return e2e_.state(); }

  // Keep::kLostSamples: frames lost before the latest one, set by the last OK_SOME_LOST or
  // WRONG_SEQUENCE result.
  [[nodiscard]] constexpr std::uint8_t lost() const noexcept requires(kKeep == Keep::kLostSamples) {
    return lost_;
  }

  // Keep::kLastGood: the message in force, and whether there has been one.
  [[nodiscard]] constexpr const Msg& held() const noexcept requires(kKeep == Keep::kLastGood) {
    return held_;
  }
  [[nodiscard]] constexpr bool has_held() const noexcept requires(kKeep == Keep::kLastGood) {
    return has_held_;
  }

 private:
  protocol::E2EReceiver e2e_;
  const protocol::SensorLayout* layout_ = &protocol::kHydraulicSensor;  // SENSOR only
  Msg latest_{};
  protocol::DecodeError decode_ = protocol::DecodeError::kOk;
  bool pending_ = false;
  std::uint8_t lost_ = 0;          // Keep::kLostSamples
  std::uint8_t last_counter_ = 0;  // Keep::kLostSamples
  Msg held_{};                     // Keep::kLastGood
  bool has_held_ = false;          // Keep::kLastGood
};

using SensorReceiver = Receiver<protocol::SensorMsg, Keep::kLostSamples>;
using ReferenceReceiver = Receiver<protocol::ReferenceMsg, Keep::kLastGood>;

}  // namespace imptrack::app
