// The codec against the DBC file (one description of the frames), CRC-8 SAE J1850 check values,
// round trips, clamping, and rejection of corrupted or short frames.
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

namespace imptrack::protocol {
namespace {

struct DbcSignal {
  unsigned start, len;
  bool is_signed;
  double factor;
};

// A minimal reader of the SG_ lines, enough to cross-check the codec's constants.
std::map<std::string, DbcSignal> read_dbc_signals() {
  std::ifstream in(IMPTRACK_DBC_PATH);
  EXPECT_TRUE(in.good()) << IMPTRACK_DBC_PATH;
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
