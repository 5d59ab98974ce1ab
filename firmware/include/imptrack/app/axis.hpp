// The hydraulic axis application's control cycle, free of OS and bus-driver types: it consumes
// received frames (id + payload) and produces the frames to send. The SIL program (sil/fw-sil)
// wraps it with the SocketCAN port; the MCU images (firmware/targets) with their own port.
//
// One cycle: REFERENCE(k) is stored; SENSOR(k) is decoded and checked (length, CRC), converted
// to controller units, the controller steps, and COMMAND(k) is encoded with SENSOR(k)'s alive
// counter echoed in SensorCounter. Frames that fail their check are counted and dropped; the
// controller never sees them. Enable: the controller starts in the safe state (null command)
// and enables bumplessly on the first valid SENSOR after a REFERENCE with EnableRequest set.
//
// Execution context: on_frame() runs in the firmware's receive/control task, one call per
// received frame; bounded time, no allocation.
#pragma once

#include <cstddef>
#include <cstdint>

#include "imptrack/controller.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/scaling.hpp"
#include "imptrack/signal_gain.hpp"

namespace imptrack::app {

struct AxisCounters {
  std::uint32_t sensor_ok = 0;
  std::uint32_t reference_ok = 0;
  std::uint32_t commands = 0;
  std::uint32_t crc_errors = 0;       // CRC mismatch on a known ID: corrupted, dropped
  std::uint32_t wrong_length = 0;     // DLC != 8 on a known ID: dropped
  std::uint32_t foreign_ids = 0;      // frames with IDs this node does not consume: ignored
  std::uint32_t reference_stale = 0;  // SENSOR(k) arrived without REFERENCE(k) (counter differs)
  std::uint32_t saturated = 0;        // steps with |u| clipped
};

template <typename Value, typename Coef>
class Axis {
 public:
  static constexpr std::size_t kN = 3;  // x = [position, velocity, pressure]
  static constexpr std::size_t kR = 2;
  using Ctrl = Controller<Value, Coef, kN, 2>;

  // Bus raw units to controller units, from the codec's factors and the build's scaling.
  struct Gains {
    RawToValue<Value> x[kN];
    RawToValue<Value> y;
    ValueToRaw<Value> u;
  };

  static constexpr Gains make_gains(const Scaling<kN, kR>& s) noexcept {
    using protocol::CommandMsg;
    using protocol::ReferenceMsg;
    using protocol::SensorMsg;
    Gains g{};
    g.x[0] = RawToValue<Value>(SensorMsg::kPosition.factor / s.x[0]);
    g.x[1] = RawToValue<Value>(SensorMsg::kVelocity.factor / s.x[1]);
    g.x[2] = RawToValue<Value>(SensorMsg::kPressure.factor / s.x[2]);
    g.y = RawToValue<Value>(ReferenceMsg::kPositionRef.factor / s.y);
    g.u = ValueToRaw<Value>(s.u / CommandMsg::kValveVoltage.factor);
    return g;
  }

  constexpr Axis(const Ctrl& controller, const Gains& gains, const Scaling<kN, kR>& s) noexcept
      : ctrl_(controller),
        gains_(gains),
        pos_to_y_(RawToValue<Value>(protocol::SensorMsg::kPosition.factor / s.y)) {}

  // Consumes one received frame. Returns true when `out` holds a COMMAND to send.
  constexpr bool on_frame(std::uint32_t id, const std::uint8_t* data, std::size_t len,
                          protocol::Payload& out) noexcept {
    using namespace protocol;
    if (id == ReferenceMsg::kId) {
      ReferenceMsg r;
      if (!count(decode(data, len, r))) return false;
      reference_ = r;
      have_reference_ = true;
      ++counters_.reference_ok;
      return false;
    }
    if (id != SensorMsg::kId) {
      ++counters_.foreign_ids;
      return false;
    }
    SensorMsg s;
    if (!count(decode(data, len, s))) return false;
    ++counters_.sensor_ok;
    if (!have_reference_ || reference_.counter != s.counter) ++counters_.reference_stale;

    Value x[kN] = {gains_.x[0](s.position), gains_.x[1](s.velocity), gains_.x[2](s.pressure)};
    const Value y = pos_to_y_(s.position);
    const Value y_r = gains_.y(reference_.position_ref);
    if (!ctrl_.enabled() && have_reference_ && reference_.enable_request) {
      ctrl_.enable(x, Value{});  // the actuator holds the null command until now
    }
    const auto r = ctrl_.step(x, y, y_r);
    if (r.saturated) ++counters_.saturated;

    CommandMsg c;
    c.counter = tx_counter_;
    tx_counter_ = static_cast<std::uint8_t>((tx_counter_ + 1u) % kCounterModulo);
    c.sensor_counter = s.counter;
    c.valve_voltage = gains_.u(r.u);
    c.im_contribution = gains_.u(r.v);
    c.state = ctrl_.enabled() ? ControllerState::kRunning : ControllerState::kSafeState;
    c.saturated = r.saturated;
    c.aw_held = r.held && ctrl_.enabled();
    encode(c, out);
    ++counters_.commands;
    last_u_ = r.u;
    return true;
  }

  // The heartbeat frame (sent by the caller at its own rate).
  constexpr void make_status(protocol::Payload& out) noexcept {
    protocol::StatusMsg m;
    m.counter = status_counter_;
    status_counter_ = static_cast<std::uint8_t>((status_counter_ + 1u) % protocol::kCounterModulo);
    m.state = ctrl_.enabled() ? protocol::ControllerState::kRunning
                              : protocol::ControllerState::kSafeState;
    m.fault_code = 0;
    const std::uint32_t errs = counters_.crc_errors + counters_.wrong_length;
    m.rx_errors = static_cast<std::uint16_t>(errs > 0xFFFFu ? 0xFFFFu : errs);
    protocol::encode(m, out);
  }

  [[nodiscard]] constexpr const AxisCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] constexpr const Ctrl& controller() const noexcept { return ctrl_; }
  [[nodiscard]] constexpr Value last_command() const noexcept { return last_u_; }

 private:
  constexpr bool count(protocol::DecodeError e) noexcept {
    if (e == protocol::DecodeError::kCrcError) ++counters_.crc_errors;
    if (e == protocol::DecodeError::kWrongLength) ++counters_.wrong_length;
    return e == protocol::DecodeError::kOk;
  }

  Ctrl ctrl_;
  Gains gains_;
  RawToValue<Value> pos_to_y_;
  protocol::ReferenceMsg reference_{};
  bool have_reference_ = false;
  std::uint8_t tx_counter_ = 0;
  std::uint8_t status_counter_ = 0;
  AxisCounters counters_{};
  Value last_u_{};
};

}  // namespace imptrack::app
