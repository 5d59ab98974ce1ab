// The bus protocol's one codec, used by the firmware and the plant alike. The authoritative
// description is firmware/protocol/imptrack.dbc (with the hydraulic SENSOR layout) and, for each
// other SENSOR layout, its own DBC beside it (imptrack_<layout>.dbc: the same frames, its SENSOR
// signals); tests/unit/test_protocol.cpp checks that every signal here has the DBC's start bit,
// length, sign and factor, and that a layout's absent signals are absent from its DBC.
//
// Every frame is classic CAN with 8 data bytes. Byte 0 is the E2E CRC-8 (SAE J1850) over the
// message's data ID (two bytes, little-endian, not transmitted) followed by bytes 1..7; bits
// 8..11 are a 4-bit alive counter. Messages are kept in raw (integer) units; `Signal` converts
// to and from physical units with rounding and clamping to the field's range.
//
// CAN IDs, by priority: SYNC 0x070, REFERENCE 0x071, SENSOR 0x101, COMMAND 0x180, STATUS 0x6F0.
// None is in CANopen's predefined connection set (SYNC 0x080, TIME 0x100, heartbeat 0x701-0x77F,
// ...) and all are in CiA 301's restricted ranges, which no CANopen node uses: an analyser or a
// mixed network does not misread them (the payloads are not CANopen). Protocol version 1 used
// 0x080, 0x100 and 0x701. The data IDs are the messages' E2E identities and did not change.
#pragma once

#include <cstddef>
#include <cstdint>

#include "imptrack/protocol/bits.hpp"
#include "imptrack/protocol/crc8.hpp"

namespace imptrack::protocol {

inline constexpr std::size_t kFrameLen = 8;
using Payload = std::uint8_t[kFrameLen];

// A signed signal: raw * factor = physical value.
struct Signal {
  unsigned start;
  unsigned len;
  double factor;

  [[nodiscard]] constexpr std::int32_t to_raw(double physical) const noexcept {
    if (physical != physical) return 0;  // NaN: the sender's plausibility check reports it
    const double scaled = physical / factor;
    const double lim = static_cast<double>(signed_max(len)) + 1.0;
    if (scaled >= lim) return static_cast<std::int32_t>(signed_max(len));
    if (scaled <= -lim) return static_cast<std::int32_t>(signed_min(len));
    auto t = static_cast<std::int64_t>(scaled);
    const double rest = scaled - static_cast<double>(t);
    if (rest >= 0.5) ++t;
    if (rest <= -0.5) --t;
    return static_cast<std::int32_t>(clamp_signed(t, len));
  }
  [[nodiscard]] constexpr double to_physical(std::int32_t raw) const noexcept {
    return static_cast<double>(raw) * factor;
  }
  [[nodiscard]] constexpr double max_physical() const noexcept {
    return static_cast<double>(signed_max(len)) * factor;
  }
  [[nodiscard]] constexpr double min_physical() const noexcept {
    return static_cast<double>(signed_min(len)) * factor;
  }
};

inline constexpr unsigned kCounterStart = 8;
inline constexpr unsigned kCounterLen = 4;
inline constexpr std::uint8_t kCounterModulo = 16;

// REFERENCE (0x071, plant in the supervisor role -> firmware): y_r for cycle k.
struct ReferenceMsg {
  static constexpr std::uint32_t kId = 0x071;
  static constexpr std::uint16_t kDataId = 0x0100;
  static constexpr Signal kPositionRef{16, 32, 1e-8};  // m
  static constexpr unsigned kEnableRequestBit = 48;

  std::uint8_t counter = 0;
  std::int32_t position_ref = 0;
  bool enable_request = false;

  static constexpr std::uint64_t pack(const ReferenceMsg& m, std::uint64_t w) noexcept {
    w = put_signed(w, kPositionRef.start, kPositionRef.len, m.position_ref);
    return put_unsigned(w, kEnableRequestBit, 1, m.enable_request ? 1u : 0u);
  }
  static constexpr void unpack(std::uint64_t w, ReferenceMsg& m) noexcept {
    m.position_ref = static_cast<std::int32_t>(get_signed(w, kPositionRef.start, kPositionRef.len));
    m.enable_request = get_unsigned(w, kEnableRequestBit, 1) != 0;
  }
};

// SENSOR (0x101, plant -> firmware): the measured plant state for cycle k, x = [x_0, x_1, x_2]
// (position, its rate, and the plant's third state). Which signals the frame carries, where and
// at what resolution is the sensor layout's (SensorLayout below): the hydraulic axis's
// (kHydraulicSensor, firmware/protocol/imptrack.dbc) or another plant's (kDcMotorSensor,
// firmware/protocol/imptrack_dc_motor.dbc). The fields hold raw layout units; an absent signal
// is not on the wire and decodes as 0.

// One state's signal in a sensor layout: where it is, its scaling and unit (as the layout's DBC
// states them), and whether the sensor provides it at all.
struct SensorSignal {
  const char* name;   // the DBC signal name (SENSOR.<name>)
  const char* state;  // the plant state it carries (a design spec's plant.states entry)
  const char* unit;   // physical unit of raw * factor
  Signal signal;
  bool present;
};

inline constexpr std::size_t kSensorStates = 3;

// Bit i set: state i. A parameter set states the signals it needs with the same mask.
using SignalMask = std::uint8_t;
inline constexpr SignalMask kAllSignals = 0b111;
constexpr SignalMask signal_bit(std::size_t i) noexcept { return static_cast<SignalMask>(1u << i); }

// The SENSOR frame of one plant: constexpr data, one entry per state.
struct SensorLayout {
  const char* name;
  SensorSignal x[kSensorStates];

  [[nodiscard]] constexpr SignalMask provides() const noexcept {
    SignalMask m = 0;
    for (std::size_t i = 0; i < kSensorStates; ++i) {
      if (x[i].present) m = static_cast<SignalMask>(m | signal_bit(i));
    }
    return m;
  }
  // The signals of `needed` that this layout does not provide (0: none missing).
  [[nodiscard]] constexpr SignalMask missing(SignalMask needed) const noexcept {
    return static_cast<SignalMask>(needed & ~provides());
  }
};

// The hydraulic axis (firmware/protocol/imptrack.dbc): protocol version 2's frame, bit for bit.
inline constexpr SensorLayout kHydraulicSensor{
    "hydraulic",
    {{"Position", "x_p", "m", {12, 22, 1e-7}, true},      // +-0.2097 m, 0.1 um
     {"Velocity", "v_p", "m/s", {34, 13, 2e-4}, true},    // +-0.8192 m/s
     {"Pressure", "P_L", "Pa", {47, 17, 250.0}, true}}};  // +-16.38 MPa

// The hydraulic axis without a velocity sensor: position and load pressure, at kHydraulicSensor's
// places and scalings (firmware/protocol/imptrack_hydraulic_position_pressure.dbc). Bits 34..46
// are not on the wire (sent as 0); a parameter set that feeds back the measured velocity refuses
// this layout.
inline constexpr SensorLayout kHydraulicPositionPressureSensor{
    "hydraulic_position_pressure",
    {kHydraulicSensor.x[0],
     {"Velocity", "v_p", "m/s", kHydraulicSensor.x[1].signal, false},
     kHydraulicSensor.x[2]}};

// The DC-motor position servo of tools/design/specs/dc_motor.toml
// (firmware/protocol/imptrack_dc_motor.dbc). Ranges from the spec's physics: |u| <= 12 V,
// K = 0.0274 V s/rad, R >= 4 ohm.
//   Angle    1 urad, 22 bits: +-2.097 rad. The reference 1 + 0.5 sin t spans 0.5..1.5 rad;
//            the resolution is 1/1000 of the spec's 1 mrad tail limit (and 1/20 of a 20 urad
//            budget); the position feedback gain |f_21| = 50.6 V/rad turns one LSB into 51 uV.
//   Speed    4 mrad/s, 18 bits: +-524 rad/s, above the no-load speed at 12 V (12 / K = 438
//            rad/s); one LSB is 1.1 mV of command through |f_22| = 0.28 V s/rad.
//   Current  4 mA, 12 bits: +-8.19 A, above the largest armature current the 12 V supply can
//            drive, a reversal at no-load speed (12 + 12) / 4 ohm = 6 A (stall: 3 A).
inline constexpr SensorLayout kDcMotorSensor{"dc_motor",
                                             {{"Angle", "theta", "rad", {12, 22, 1e-6}, true},
                                              {"Speed", "omega", "rad/s", {34, 18, 4e-3}, true},
                                              {"Current", "i_a", "A", {52, 12, 4e-3}, true}}};

// Every layout (sensor set) the firmware and the plant know. The plant of a spec picks the first
// whose states are its plant.states; --sensor-set picks one by name.
inline constexpr const SensorLayout* kSensorLayouts[] = {
    &kHydraulicSensor, &kHydraulicPositionPressureSensor, &kDcMotorSensor};

constexpr bool same_name(const char* a, const char* b) noexcept {
  while (*a != '\0' && *a == *b) {
    ++a;
    ++b;
  }
  return *a == *b;
}

// The layout whose states are `states[0..n)` in order, or null.
constexpr const SensorLayout* find_sensor_layout(const char* const* states,
                                                 std::size_t n) noexcept {
  if (n != kSensorStates) return nullptr;
  for (const SensorLayout* l : kSensorLayouts) {
    bool same = true;
    for (std::size_t i = 0; same && i < n; ++i) same = same_name(states[i], l->x[i].state);
    if (same) return l;
  }
  return nullptr;
}

// The layout called `name`, or null.
constexpr const SensorLayout* find_sensor_layout_named(const char* name) noexcept {
  for (const SensorLayout* l : kSensorLayouts) {
    if (same_name(name, l->name)) return l;
  }
  return nullptr;
}

// Whether two layouts carry the same states in the same order (one plant's sensor sets).
constexpr bool same_states(const SensorLayout& a, const SensorLayout& b) noexcept {
  for (std::size_t i = 0; i < kSensorStates; ++i) {
    if (!same_name(a.x[i].state, b.x[i].state)) return false;
  }
  return true;
}

struct SensorMsg {
  static constexpr std::uint32_t kId = 0x101;
  static constexpr std::uint16_t kDataId = 0x0101;
  // The hydraulic layout's signals (what encode/decode without a layout use).
  static constexpr Signal kPosition = kHydraulicSensor.x[0].signal;  // m,   +-0.2097 m
  static constexpr Signal kVelocity = kHydraulicSensor.x[1].signal;  // m/s, +-0.8192 m/s
  static constexpr Signal kPressure = kHydraulicSensor.x[2].signal;  // Pa,  +-16.38 MPa

  std::uint8_t counter = 0;
  std::int32_t position = 0;  // x_0
  std::int32_t velocity = 0;  // x_1
  std::int32_t pressure = 0;  // x_2

  [[nodiscard]] constexpr std::int32_t raw(std::size_t i) const noexcept {
    return i == 0 ? position : i == 1 ? velocity : pressure;
  }
  constexpr void set_raw(std::size_t i, std::int32_t v) noexcept {
    (i == 0 ? position : i == 1 ? velocity : pressure) = v;
  }

  static constexpr std::uint64_t pack(const SensorMsg& m, std::uint64_t w,
                                      const SensorLayout& l) noexcept {
    for (std::size_t i = 0; i < kSensorStates; ++i) {
      const SensorSignal& s = l.x[i];
      if (s.present) w = put_signed(w, s.signal.start, s.signal.len, m.raw(i));
    }
    return w;
  }
  static constexpr void unpack(std::uint64_t w, SensorMsg& m, const SensorLayout& l) noexcept {
    for (std::size_t i = 0; i < kSensorStates; ++i) {
      const SensorSignal& s = l.x[i];
      m.set_raw(i, s.present
                       ? static_cast<std::int32_t>(get_signed(w, s.signal.start, s.signal.len))
                       : 0);
    }
  }
  static constexpr std::uint64_t pack(const SensorMsg& m, std::uint64_t w) noexcept {
    return pack(m, w, kHydraulicSensor);
  }
  static constexpr void unpack(std::uint64_t w, SensorMsg& m) noexcept {
    unpack(w, m, kHydraulicSensor);
  }
};

enum class ControllerState : std::uint8_t { kInit = 0, kSafeState = 1, kRunning = 2, kFault = 3 };

// COMMAND (0x180, firmware -> plant): the valve voltage computed from SENSOR(k).
struct CommandMsg {
  static constexpr std::uint32_t kId = 0x180;
  static constexpr std::uint16_t kDataId = 0x0180;
  static constexpr unsigned kSensorCounterStart = 12;
  static constexpr Signal kValveVoltage{16, 16, 0.0005};    // V
  static constexpr Signal kImContribution{32, 16, 0.0005};  // V
  static constexpr unsigned kStateStart = 48;
  static constexpr unsigned kSaturatedBit = 52;
  static constexpr unsigned kAwHeldBit = 53;

  std::uint8_t counter = 0;
  std::uint8_t sensor_counter = 0;
  std::int32_t valve_voltage = 0;
  std::int32_t im_contribution = 0;
  ControllerState state = ControllerState::kInit;
  bool saturated = false;
  bool aw_held = false;

  static constexpr std::uint64_t pack(const CommandMsg& m, std::uint64_t w) noexcept {
    w = put_unsigned(w, kSensorCounterStart, 4, m.sensor_counter & 0xFu);
    w = put_signed(w, kValveVoltage.start, kValveVoltage.len, m.valve_voltage);
    w = put_signed(w, kImContribution.start, kImContribution.len, m.im_contribution);
    w = put_unsigned(w, kStateStart, 4, static_cast<std::uint8_t>(m.state) & 0xFu);
    w = put_unsigned(w, kSaturatedBit, 1, m.saturated ? 1u : 0u);
    return put_unsigned(w, kAwHeldBit, 1, m.aw_held ? 1u : 0u);
  }
  static constexpr void unpack(std::uint64_t w, CommandMsg& m) noexcept {
    m.sensor_counter = static_cast<std::uint8_t>(get_unsigned(w, kSensorCounterStart, 4));
    m.valve_voltage =
        static_cast<std::int32_t>(get_signed(w, kValveVoltage.start, kValveVoltage.len));
    m.im_contribution =
        static_cast<std::int32_t>(get_signed(w, kImContribution.start, kImContribution.len));
    m.state = static_cast<ControllerState>(get_unsigned(w, kStateStart, 4));
    m.saturated = get_unsigned(w, kSaturatedBit, 1) != 0;
    m.aw_held = get_unsigned(w, kAwHeldBit, 1) != 0;
  }
};

// STATUS (0x6F0, firmware heartbeat; in SYNC-synchronised operation one per cycle).
struct StatusMsg {
  static constexpr std::uint32_t kId = 0x6F0;
  static constexpr std::uint16_t kDataId = 0x0701;
  static constexpr std::uint16_t kOverrunsMax = 4095;  // 12 bits, saturating

  std::uint8_t counter = 0;
  ControllerState state = ControllerState::kInit;
  std::uint16_t fault_code = 0;
  std::uint16_t overruns = 0;
  // The alive counter of the SYNC (or SENSOR) frame of the cycle this STATUS closes: a time
  // master pacing the loop by SYNC frames knows which cycle has finished.
  std::uint8_t cycle_counter = 0;
  std::uint16_t rx_errors = 0;

  static constexpr std::uint64_t pack(const StatusMsg& m, std::uint64_t w) noexcept {
    w = put_unsigned(w, 12, 4, static_cast<std::uint8_t>(m.state) & 0xFu);
    w = put_unsigned(w, 16, 16, m.fault_code);
    w = put_unsigned(w, 32, 12, m.overruns > kOverrunsMax ? kOverrunsMax : m.overruns);
    w = put_unsigned(w, 44, 4, m.cycle_counter & 0xFu);
    return put_unsigned(w, 48, 16, m.rx_errors);
  }
  static constexpr void unpack(std::uint64_t w, StatusMsg& m) noexcept {
    m.state = static_cast<ControllerState>(get_unsigned(w, 12, 4));
    m.fault_code = static_cast<std::uint16_t>(get_unsigned(w, 16, 16));
    m.overruns = static_cast<std::uint16_t>(get_unsigned(w, 32, 12));
    m.cycle_counter = static_cast<std::uint8_t>(get_unsigned(w, 44, 4));
    m.rx_errors = static_cast<std::uint16_t>(get_unsigned(w, 48, 16));
  }
};

// SYNC (0x070, time master -> firmware): the cycle trigger when the loop is paced by the bus
// (in the manner of CANopen SYNC) instead of the firmware's own timer. The SIL fault campaign
// uses it to run on plant time in a VM that cannot hold 1 kHz deadlines. Carries only the alive
// counter, equal to the counter of SENSOR(k) of the same cycle.
struct SyncMsg {
  static constexpr std::uint32_t kId = 0x070;
  static constexpr std::uint16_t kDataId = 0x0080;

  std::uint8_t counter = 0;

  static constexpr std::uint64_t pack(const SyncMsg&, std::uint64_t w) noexcept { return w; }
  static constexpr void unpack(std::uint64_t, SyncMsg&) noexcept {}
};

// CRC over the data ID (little-endian, not transmitted) and payload bytes 1..7.
constexpr std::uint8_t frame_crc(std::uint16_t data_id, const Payload& p) noexcept {
  const std::uint8_t id[2] = {static_cast<std::uint8_t>(data_id & 0xFFu),
                              static_cast<std::uint8_t>(data_id >> 8)};
  std::uint8_t crc = crc8_update(kCrc8Init, id, 2);
  crc = crc8_update(crc, p + 1, kFrameLen - 1);
  return crc8_finish(crc);
}

// Encodes a message, its alive counter and its CRC.
template <class M>
constexpr void encode(const M& m, Payload& out) noexcept {
  std::uint64_t w = put_unsigned(0, kCounterStart, kCounterLen, m.counter & 0xFu);
  w = M::pack(m, w);
  store_le64(w, out);
  out[0] = frame_crc(M::kDataId, out);
}

// SENSOR in the given layout.
constexpr void encode(const SensorMsg& m, const SensorLayout& l, Payload& out) noexcept {
  std::uint64_t w = put_unsigned(0, kCounterStart, kCounterLen, m.counter & 0xFu);
  w = SensorMsg::pack(m, w, l);
  store_le64(w, out);
  out[0] = frame_crc(SensorMsg::kDataId, out);
}

enum class DecodeError : std::uint8_t {
  kOk = 0,
  kWrongLength,  // not 8 data bytes: rejected and counted
  kCrcError,     // CRC mismatch (corruption, or a frame of another message on this ID)
};

constexpr const char* to_string(DecodeError e) noexcept {
  switch (e) {
    case DecodeError::kOk: return "ok";
    case DecodeError::kWrongLength: return "wrong length";
    case DecodeError::kCrcError: return "CRC error";
  }
  return "unknown";
}

// Decodes and checks length and CRC. `out` is written only when the result is kOk. The alive
// counter is evaluated by the E2E receiver state (imptrack/protocol/e2e.hpp), not here.
template <class M>
[[nodiscard]] constexpr DecodeError decode(const std::uint8_t* data, std::size_t len,
                                           M& out) noexcept {
  if (len != kFrameLen || data == nullptr) return DecodeError::kWrongLength;
  Payload p{};
  for (std::size_t i = 0; i < kFrameLen; ++i) p[i] = data[i];
  if (frame_crc(M::kDataId, p) != p[0]) return DecodeError::kCrcError;
  const std::uint64_t w = load_le64(p);
  M m{};
  m.counter = static_cast<std::uint8_t>(get_unsigned(w, kCounterStart, kCounterLen));
  M::unpack(w, m);
  out = m;
  return DecodeError::kOk;
}

// SENSOR in the given layout (as decode() above).
[[nodiscard]] constexpr DecodeError decode(const std::uint8_t* data, std::size_t len,
                                           const SensorLayout& l, SensorMsg& out) noexcept {
  if (len != kFrameLen || data == nullptr) return DecodeError::kWrongLength;
  Payload p{};
  for (std::size_t i = 0; i < kFrameLen; ++i) p[i] = data[i];
  if (frame_crc(SensorMsg::kDataId, p) != p[0]) return DecodeError::kCrcError;
  const std::uint64_t w = load_le64(p);
  SensorMsg m{};
  m.counter = static_cast<std::uint8_t>(get_unsigned(w, kCounterStart, kCounterLen));
  SensorMsg::unpack(w, m, l);
  out = m;
  return DecodeError::kOk;
}

}  // namespace imptrack::protocol
