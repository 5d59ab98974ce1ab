// The codec against the DBC file (one description of the frames), CRC-8 SAE J1850 check values,
// round trips, clamping, and rejection of corrupted or short frames.
#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "imptrack/protocol/crc8.hpp"
#include "imptrack/protocol/messages.hpp"

#ifndef IMPTRACK_DBC_PATH
#error "IMPTRACK_DBC_PATH must name firmware/protocol/imptrack.dbc"
#endif
#ifndef IMPTRACK_PROTOCOL_DIR
#error "IMPTRACK_PROTOCOL_DIR must name firmware/protocol"
#endif

namespace imptrack::protocol {
namespace {

struct DbcSignal {
  unsigned start, len;
  bool is_signed;
  double factor;
};

// A minimal reader of the SG_ lines, enough to cross-check the codec's constants.
std::map<std::string, DbcSignal> read_dbc_signals(const std::string& path = IMPTRACK_DBC_PATH) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::map<std::string, DbcSignal> out;
  std::string line, message;
  const std::regex bo(R"(^BO_\s+(\d+)\s+(\w+):)");
  const std::regex sg(R"(^\s*SG_\s+(\w+)\s*:\s*(\d+)\|(\d+)@1([+-])\s*\(([^,]+),([^)]+)\))");
  std::smatch m;
  while (std::getline(in, line)) {
    if (std::regex_search(line, m, bo)) message = m[2];
    if (std::regex_search(line, m, sg)) {
      out[message + "." + std::string(m[1])] =
          DbcSignal{static_cast<unsigned>(std::stoul(m[2])),
                    static_cast<unsigned>(std::stoul(m[3])), m[4] == "-", std::stod(m[5])};
    }
  }
  return out;
}

void expect_signal(const std::map<std::string, DbcSignal>& dbc, const std::string& name,
                   const Signal& s) {
  ASSERT_TRUE(dbc.count(name)) << name << " missing from the DBC";
  const DbcSignal& d = dbc.at(name);
  EXPECT_EQ(d.start, s.start) << name;
  EXPECT_EQ(d.len, s.len) << name;
  EXPECT_TRUE(d.is_signed) << name;
  EXPECT_DOUBLE_EQ(d.factor, s.factor) << name;
}

TEST(Protocol, CodecMatchesTheDbcFile) {
  const auto dbc = read_dbc_signals();
  expect_signal(dbc, "REFERENCE.PositionRef", ReferenceMsg::kPositionRef);
  expect_signal(dbc, "SENSOR.Position", SensorMsg::kPosition);
  expect_signal(dbc, "SENSOR.Velocity", SensorMsg::kVelocity);
  expect_signal(dbc, "SENSOR.Pressure", SensorMsg::kPressure);
  expect_signal(dbc, "COMMAND.ValveVoltage", CommandMsg::kValveVoltage);
  expect_signal(dbc, "COMMAND.ImContribution", CommandMsg::kImContribution);
  for (const char* msg : {"REFERENCE", "SENSOR", "COMMAND", "STATUS"}) {
    const auto crc = dbc.at(std::string(msg) + ".Crc");
    EXPECT_EQ(crc.start, 0u);
    EXPECT_EQ(crc.len, 8u);
    const auto ctr = dbc.at(std::string(msg) + ".AliveCounter");
    EXPECT_EQ(ctr.start, kCounterStart);
    EXPECT_EQ(ctr.len, kCounterLen);
  }
  EXPECT_EQ(dbc.at("COMMAND.SensorCounter").start, CommandMsg::kSensorCounterStart);
}

// A layout's DBC: imptrack.dbc for the hydraulic layout, imptrack_<layout>.dbc for another.
std::string layout_dbc(const SensorLayout& l) {
  const std::string dir = IMPTRACK_PROTOCOL_DIR;
  return &l == &kHydraulicSensor ? std::string(IMPTRACK_DBC_PATH)
                                 : dir + "/imptrack_" + l.name + ".dbc";
}

// The DBC's unit of a signal ("m/s" from `SG_ ... "m/s" FIRMWARE`), empty when not found.
std::string dbc_unit(const std::string& path, const std::string& message,
                     const std::string& signal) {
  std::ifstream in(path);
  std::string line, current;
  const std::regex bo(R"(^BO_\s+(\d+)\s+(\w+):)");
  const std::regex sg(R"re(^\s*SG_\s+(\w+)\s*:.*"([^"]*)")re");
  std::smatch m;
  while (std::getline(in, line)) {
    if (std::regex_search(line, m, bo)) current = m[2];
    if (current == message && std::regex_search(line, m, sg) && m[1] == signal) return m[2];
  }
  return {};
}

TEST(Protocol, EverySensorLayoutMatchesItsDbcFile) {
  for (const SensorLayout* l : kSensorLayouts) {
    const std::string path = layout_dbc(*l);
    const auto dbc = read_dbc_signals(path);
    SCOPED_TRACE(path);
    std::size_t sensor_signals = 0;
    for (const auto& [name, s] : dbc) {
      if (name.rfind("SENSOR.", 0) == 0) ++sensor_signals;
    }
    std::size_t present = 0;
    for (const SensorSignal& s : l->x) {
      const std::string name = std::string("SENSOR.") + s.name;
      // Present in the layout exactly when the DBC carries it: the DBC says what the sensor
      // set provides.
      EXPECT_EQ(dbc.count(name) == 1, s.present) << name;
      if (!s.present) continue;
      ++present;
      expect_signal(dbc, name, s.signal);
      EXPECT_EQ(dbc_unit(path, "SENSOR", s.name), s.unit) << name;
    }
    EXPECT_EQ(sensor_signals, present + 2) << "SENSOR signals besides Crc, AliveCounter";
    // Every other frame is the protocol's, as imptrack.dbc has it.
    expect_signal(dbc, "REFERENCE.PositionRef", ReferenceMsg::kPositionRef);
    expect_signal(dbc, "COMMAND.ValveVoltage", CommandMsg::kValveVoltage);
    expect_signal(dbc, "COMMAND.ImContribution", CommandMsg::kImContribution);
    const auto base = read_dbc_signals();
    for (const auto& [name, s] : base) {
      if (name.rfind("SENSOR.", 0) == 0 && name != "SENSOR.Crc" && name != "SENSOR.AliveCounter") {
        continue;
      }
      ASSERT_TRUE(dbc.count(name)) << name;
      EXPECT_EQ(dbc.at(name).start, s.start) << name;
      EXPECT_EQ(dbc.at(name).len, s.len) << name;
      EXPECT_EQ(dbc.at(name).is_signed, s.is_signed) << name;
      EXPECT_DOUBLE_EQ(dbc.at(name).factor, s.factor) << name;
    }
  }
}

TEST(Protocol, SensorLayoutsRoundTripEveryPresentSignalAndOnlyThose) {
  for (const SensorLayout* l : kSensorLayouts) {
    SCOPED_TRACE(l->name);
    SensorMsg m;
    m.counter = 9;
    std::uint64_t bits = 0;
    for (std::size_t i = 0; i < kSensorStates; ++i) {
      const Signal& s = l->x[i].signal;
      m.set_raw(i, static_cast<std::int32_t>(signed_min(s.len) + static_cast<std::int64_t>(i) + 1));
      if (l->x[i].present) bits |= bit_mask(s.len) << s.start;
    }
    EXPECT_EQ(bits & bit_mask(12), 0u) << "a signal overlaps the CRC or the counter";
    Payload p{};
    encode(m, *l, p);
    SensorMsg back;
    ASSERT_EQ(decode(p, kFrameLen, *l, back), DecodeError::kOk);
    EXPECT_EQ(back.counter, 9);
    for (std::size_t i = 0; i < kSensorStates; ++i) {
      EXPECT_EQ(back.raw(i), l->x[i].present ? m.raw(i) : 0) << i;
    }
  }
  // The hydraulic layout is the frame of the codec without a layout, bit for bit.
  SensorMsg m;
  m.position = -1234567;
  m.velocity = 2345;
  m.pressure = -45678;
  Payload a{}, b{};
  encode(m, a);
  encode(m, kHydraulicSensor, b);
  for (std::size_t i = 0; i < kFrameLen; ++i) EXPECT_EQ(a[i], b[i]) << i;
}

TEST(Protocol, DcMotorLayoutCoversTheSpecsPhysicsAtItsResolution) {
  const SensorLayout& l = kDcMotorSensor;
  EXPECT_EQ(find_sensor_layout(std::array<const char*, 3>{"theta", "omega", "i_a"}.data(), 3), &l);
  EXPECT_EQ(find_sensor_layout(std::array<const char*, 3>{"x_p", "v_p", "P_L"}.data(), 3),
            &kHydraulicSensor);
  EXPECT_EQ(find_sensor_layout(std::array<const char*, 3>{"x_p", "v_p", "q"}.data(), 3), nullptr);
  // dc_motor.toml: y_r = 1 + 0.5 sin t (0.5..1.5 rad), 12 V, K = 0.0274 V s/rad, R >= 4 ohm.
  EXPECT_GT(l.x[0].signal.max_physical(), 2.0);
  EXPECT_LE(l.x[0].signal.factor, 1e-3 / 1000);                  // 1/1000 of the 1 mrad tail limit
  EXPECT_GT(l.x[1].signal.max_physical(), 12.0 / 0.0274);        // no-load speed at 12 V
  EXPECT_GT(l.x[2].signal.max_physical(), (12.0 + 12.0) / 4.0);  // reversal at no-load speed
  EXPECT_NEAR(l.x[0].signal.to_physical(l.x[0].signal.to_raw(1.2345678)), 1.2345678, 0.5e-6);
}

// BO_ lines: message name -> CAN ID.
std::map<std::string, std::uint32_t> read_dbc_ids() {
  std::ifstream in(IMPTRACK_DBC_PATH);
  EXPECT_TRUE(in.good()) << IMPTRACK_DBC_PATH;
  std::map<std::string, std::uint32_t> out;
  std::string line;
  const std::regex bo(R"(^BO_\s+(\d+)\s+(\w+):)");
  std::smatch m;
  while (std::getline(in, line)) {
    if (std::regex_search(line, m, bo)) out[m[2]] = static_cast<std::uint32_t>(std::stoul(m[1]));
  }
  return out;
}

// CANopen's predefined connection set (CiA 301): an ID there is read by a CANopen analyser as
// NMT, SYNC, EMCY, TIME, a PDO, an SDO or a heartbeat.
bool canopen_predefined(std::uint32_t id) {
  return id == 0x000 || (id >= 0x080 && id <= 0x100) || (id >= 0x181 && id <= 0x57F) ||
         (id >= 0x581 && id <= 0x67F) || (id >= 0x701 && id <= 0x77F);
}

TEST(Protocol, CanIdsMatchTheDbcKeepTheirPriorityAndStayOffCanopen) {
  const auto ids = read_dbc_ids();
  ASSERT_EQ(ids.size(), 5u);
  EXPECT_EQ(ids.at("SYNC"), SyncMsg::kId);
  EXPECT_EQ(ids.at("REFERENCE"), ReferenceMsg::kId);
  EXPECT_EQ(ids.at("SENSOR"), SensorMsg::kId);
  EXPECT_EQ(ids.at("COMMAND"), CommandMsg::kId);
  EXPECT_EQ(ids.at("STATUS"), StatusMsg::kId);
  // Lower ID wins arbitration: SYNC > REFERENCE > SENSOR (REFERENCE(k) is on the bus before
  // the SENSOR(k) that triggers the cycle) > COMMAND > STATUS.
  EXPECT_LT(SyncMsg::kId, ReferenceMsg::kId);
  EXPECT_LT(ReferenceMsg::kId, SensorMsg::kId);
  EXPECT_LT(SensorMsg::kId, CommandMsg::kId);
  EXPECT_LT(CommandMsg::kId, StatusMsg::kId);
  for (const auto& [name, id] : ids) {
    EXPECT_FALSE(canopen_predefined(id)) << name << " 0x" << std::hex << id;
    EXPECT_LE(id, 0x7FFu) << name << ": an 11-bit ID";
  }
  // The E2E data IDs are the messages' identities: distinct, and unchanged by the renumbering.
  EXPECT_EQ(SyncMsg::kDataId, 0x0080);
  EXPECT_EQ(ReferenceMsg::kDataId, 0x0100);
  EXPECT_EQ(SensorMsg::kDataId, 0x0101);
  EXPECT_EQ(CommandMsg::kDataId, 0x0180);
  EXPECT_EQ(StatusMsg::kDataId, 0x0701);
}

TEST(Protocol, SignalsDoNotOverlapAndFillAtMost64Bits) {
  // Per message, mark every bit; an overlap would be counted twice.
  const auto dbc = read_dbc_signals();
  std::map<std::string, std::uint64_t> used;
  for (const auto& [name, s] : dbc) {
    const std::string msg = name.substr(0, name.find('.'));
    const std::uint64_t mask = bit_mask(s.len) << s.start;
    EXPECT_LE(s.start + s.len, 64u) << name;
    EXPECT_EQ(used[msg] & mask, 0u) << name << " overlaps another signal";
    used[msg] |= mask;
  }
}

TEST(Crc8, J1850CheckValue) {
  const std::uint8_t text[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(crc8_j1850(text, sizeof text), 0x4B);
  // Published SAE J1850 test vectors (AUTOSAR CRC library specification).
  const std::uint8_t zeros[] = {0, 0, 0, 0};
  EXPECT_EQ(crc8_j1850(zeros, 4), 0x59);
  const std::uint8_t v2[] = {0xF2, 0x01, 0x83};
  EXPECT_EQ(crc8_j1850(v2, 3), 0x37);
  const std::uint8_t v3[] = {0xFF, 0xFF, 0xFF, 0xFF};
  EXPECT_EQ(crc8_j1850(v3, 4), 0x74);
}

TEST(Protocol, SensorRoundTripsAndQuantisesToTheStatedResolution) {
  SensorMsg m;
  m.counter = 13;
  m.position = SensorMsg::kPosition.to_raw(0.0123456);
  m.velocity = SensorMsg::kVelocity.to_raw(-0.004321);
  m.pressure = SensorMsg::kPressure.to_raw(1.58e6);
  Payload p{};
  encode(m, p);
  SensorMsg back;
  ASSERT_EQ(decode(p, kFrameLen, back), DecodeError::kOk);
  EXPECT_EQ(back.counter, 13);
  EXPECT_NEAR(SensorMsg::kPosition.to_physical(back.position), 0.0123456, 0.5e-7);
  EXPECT_NEAR(SensorMsg::kVelocity.to_physical(back.velocity), -0.004321, 1e-4);
  EXPECT_NEAR(SensorMsg::kPressure.to_physical(back.pressure), 1.58e6, 125.0);
}

TEST(Protocol, OutOfRangeValuesClampToTheFieldLimits) {
  EXPECT_EQ(SensorMsg::kPosition.to_raw(1.0), (1 << 21) - 1);
  EXPECT_EQ(SensorMsg::kPosition.to_raw(-1.0), -(1 << 21));
  EXPECT_EQ(SensorMsg::kPressure.to_raw(1e12), (1 << 16) - 1);
  EXPECT_EQ(SensorMsg::kPressure.to_raw(std::nan("")), 0);
  SensorMsg m;
  m.position = SensorMsg::kPosition.to_raw(-1.0);
  m.velocity = SensorMsg::kVelocity.to_raw(-5.0);
  m.pressure = SensorMsg::kPressure.to_raw(-1e9);
  Payload p{};
  encode(m, p);
  SensorMsg back;
  ASSERT_EQ(decode(p, kFrameLen, back), DecodeError::kOk);
  EXPECT_EQ(back.position, m.position);
  EXPECT_EQ(back.velocity, m.velocity);
  EXPECT_EQ(back.pressure, m.pressure);
}

TEST(Protocol, CommandAndStatusAndReferenceRoundTrip) {
  CommandMsg c;
  c.counter = 15;
  c.sensor_counter = 7;
  c.valve_voltage = CommandMsg::kValveVoltage.to_raw(-9.9995);
  c.im_contribution = CommandMsg::kImContribution.to_raw(3.25);
  c.state = ControllerState::kRunning;
  c.saturated = true;
  c.aw_held = true;
  Payload p{};
  encode(c, p);
  CommandMsg cb;
  ASSERT_EQ(decode(p, kFrameLen, cb), DecodeError::kOk);
  EXPECT_EQ(cb.counter, 15);
  EXPECT_EQ(cb.sensor_counter, 7);
  EXPECT_EQ(cb.valve_voltage, c.valve_voltage);
  EXPECT_EQ(cb.im_contribution, c.im_contribution);
  EXPECT_EQ(cb.state, ControllerState::kRunning);
  EXPECT_TRUE(cb.saturated);
  EXPECT_TRUE(cb.aw_held);

  StatusMsg s;
  s.counter = 2;
  s.state = ControllerState::kFault;
  s.fault_code = 0x8130;
  s.overruns = 65535;  // saturates at the 12-bit field's maximum
  s.cycle_counter = 9;
  s.rx_errors = 12;
  encode(s, p);
  StatusMsg sb;
  ASSERT_EQ(decode(p, kFrameLen, sb), DecodeError::kOk);
  EXPECT_EQ(sb.fault_code, 0x8130);
  EXPECT_EQ(sb.overruns, StatusMsg::kOverrunsMax);
  EXPECT_EQ(sb.cycle_counter, 9);
  EXPECT_EQ(sb.rx_errors, 12);
  EXPECT_EQ(sb.state, ControllerState::kFault);

  SyncMsg y;
  y.counter = 11;
  encode(y, p);
  SyncMsg yb;
  ASSERT_EQ(decode(p, kFrameLen, yb), DecodeError::kOk);
  EXPECT_EQ(yb.counter, 11);
  SensorMsg as_sensor;  // a SYNC payload never passes as another message (data ID in the CRC)
  EXPECT_EQ(decode(p, kFrameLen, as_sensor), DecodeError::kCrcError);

  ReferenceMsg r;
  r.position_ref = ReferenceMsg::kPositionRef.to_raw(-0.0199999);
  r.enable_request = true;
  encode(r, p);
  ReferenceMsg rb;
  ASSERT_EQ(decode(p, kFrameLen, rb), DecodeError::kOk);
  EXPECT_EQ(rb.position_ref, r.position_ref);
  EXPECT_TRUE(rb.enable_request);
}

TEST(Protocol, EverySingleBitFlipIsDetected) {
  SensorMsg m;
  m.counter = 5;
  m.position = 123456;
  m.velocity = -77;
  m.pressure = 6320;
  Payload p{};
  encode(m, p);
  int detected = 0;
  for (int bit = 0; bit < 64; ++bit) {
    Payload q{};
    for (std::size_t i = 0; i < kFrameLen; ++i) q[i] = p[i];
    q[bit / 8] = static_cast<std::uint8_t>(q[bit / 8] ^ (1u << (bit % 8)));
    SensorMsg out;
    if (decode(q, kFrameLen, out) == DecodeError::kCrcError) ++detected;
  }
  EXPECT_EQ(detected, 64);
}

TEST(Protocol, DataIdSeparatesMessagesWithTheSamePayload) {
  // A SENSOR payload presented as a COMMAND fails the CRC: the data ID is part of it.
  SensorMsg m;
  m.position = 42;
  Payload p{};
  encode(m, p);
  CommandMsg c;
  EXPECT_EQ(decode(p, kFrameLen, c), DecodeError::kCrcError);
}

TEST(Protocol, WrongLengthIsRejectedWithoutReading) {
  Payload p{};
  SensorMsg m;
  EXPECT_EQ(decode(p, 7, m), DecodeError::kWrongLength);
  EXPECT_EQ(decode(p, 0, m), DecodeError::kWrongLength);
  EXPECT_EQ(decode<SensorMsg>(nullptr, 8, m), DecodeError::kWrongLength);
}

}  // namespace
}  // namespace imptrack::protocol
