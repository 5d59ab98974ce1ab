// DBC reader and decoding.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <fstream>
#include <span>

#include "imptrack/timing/analyzer.hpp"
#include "imptrack/timing/dbc.hpp"

using namespace imptrack::timing;

#ifndef IMPTRACK_TIMING_TEST_DATA
#error "IMPTRACK_TIMING_TEST_DATA must point at tests/timing/data"
#endif

namespace {
const Dbc& test_dbc() {
  static const Dbc db = load_dbc(IMPTRACK_TIMING_TEST_DATA "/imptrack_test.dbc");
  return db;
}
std::span<const std::uint8_t> bytes(const std::array<std::uint8_t, 8>& a) {
  return {a.data(), a.size()};
}
}  // namespace

TEST(Dbc, MessagesAndSignalsOfTheDraft) {
  const Dbc& db = test_dbc();
  EXPECT_TRUE(db.errors.empty()) << db.errors.front().line << ": " << db.errors.front().reason;
  ASSERT_EQ(db.messages.size(), 5u);
  const Message* sensor = db.find(0x101);
  ASSERT_NE(sensor, nullptr);
  EXPECT_EQ(sensor->name, "SENSOR");
  EXPECT_EQ(sensor->dlc, 8u);
  EXPECT_EQ(sensor->sender, "Plant");
  ASSERT_EQ(sensor->signals.size(), 5u);
  const Signal* pos = sensor->find_signal("Position");
  ASSERT_NE(pos, nullptr);
  EXPECT_EQ(pos->start_bit, 12u);
  EXPECT_EQ(pos->length, 22u);
  EXPECT_EQ(pos->order, ByteOrder::intel);
  EXPECT_TRUE(pos->is_signed);
  EXPECT_DOUBLE_EQ(pos->factor, 1e-7);
  EXPECT_DOUBLE_EQ(pos->offset, 0.0);
  EXPECT_DOUBLE_EQ(pos->minimum, -0.2097152);
  EXPECT_DOUBLE_EQ(pos->maximum, 0.2097151);
  EXPECT_EQ(pos->unit, "m");
  ASSERT_EQ(pos->receivers.size(), 1u);
  EXPECT_EQ(pos->receivers[0], "Firmware");
  const Message* cmd = db.find_by_name("COMMAND");
  ASSERT_NE(cmd, nullptr);
  EXPECT_EQ(cmd->id, 0x180u);
  const Signal* sc = cmd->find_signal("SensorCounter");
  ASSERT_NE(sc, nullptr);
  EXPECT_EQ(sc->start_bit, 12u);
  EXPECT_EQ(sc->length, 4u);
  EXPECT_FALSE(sc->is_signed);
}

TEST(Dbc, SkippedStatementsAreCountedIncludingMultiLine) {
  const Dbc& db = test_dbc();
  EXPECT_EQ(db.skipped.at("CM_"), 3u);   // one of them spans two lines
  EXPECT_EQ(db.skipped.at("VAL_"), 2u);  // one of them spans two lines
  EXPECT_EQ(db.skipped.at("BA_DEF_"), 1u);
  EXPECT_EQ(db.skipped.at("BA_"), 1u);
  EXPECT_EQ(db.skipped.at("VERSION"), 1u);
}

TEST(Dbc, ExtendedMotorolaSignedAndMultiplexed) {
  const Dbc& db = test_dbc();
  const Message* m = db.find(0x18FF0001u | 0x80000000u);
  ASSERT_NE(m, nullptr);
  EXPECT_TRUE(m->extended);
  EXPECT_EQ(m->id, 0x18FF0001u);
  const Signal* be = m->find_signal("BigEndian16");
  const Signal* nib = m->find_signal("Nibble");
  const Signal* mux = m->find_signal("Mux");
  const Signal* a = m->find_signal("MuxedA");
  const Signal* b = m->find_signal("MuxedB");
  ASSERT_TRUE(be && nib && mux && a && b);
  EXPECT_EQ(be->order, ByteOrder::motorola);
  EXPECT_TRUE(mux->is_multiplexer);
  EXPECT_EQ(a->mux_id, 1u);
  EXPECT_EQ(b->mux_id, 2u);
  ASSERT_EQ(nib->receivers.size(), 2u);
  const std::array<std::uint8_t, 8> d{0x12, 0x34, 0xA9, 0, 0xFE, 0, 0, 0x02};
  EXPECT_EQ(be->raw_unsigned(bytes(d)), 0x1234u);           // bytes 0,1 big-endian
  EXPECT_EQ(nib->raw(bytes(d)), -7);                        // low nibble of 0xA9 = 0b1001 -> -7
  EXPECT_DOUBLE_EQ(nib->physical(bytes(d)), -7 * 0.5 - 1);  // factor 0.5, offset -1
  EXPECT_EQ(mux->raw_unsigned(bytes(d)), 2u);
  EXPECT_EQ(b->raw(bytes(d)), -2);  // 0xFE signed
  // Motorola across a byte boundary: start bit 11 (byte 1 bit 3), 8 bits -> byte1[3:0] byte2[7:4]
  Signal s;
  s.order = ByteOrder::motorola;
  s.start_bit = 11;
  s.length = 8;
  const std::array<std::uint8_t, 8> e{0, 0x0A, 0xB0, 0, 0, 0, 0, 0};
  EXPECT_EQ(s.raw_unsigned(bytes(e)), 0xABu);
  EXPECT_TRUE(s.fits(3));
  EXPECT_FALSE(s.fits(2));
}

TEST(Dbc, IntelSignedValuesOfTheSensorFrame) {
  const Message* m = test_dbc().find(0x101);
  ASSERT_NE(m, nullptr);
  // Position raw = -1000 (22-bit two's complement) at bit 12; Velocity raw = 1234 at bit 34;
  // Pressure raw = -2 at bit 48.
  std::uint64_t raw = 0;
  raw |= std::uint64_t{0x5} << 8;                  // AliveCounter 5
  raw |= (std::uint64_t(-1000) & 0x3FFFFF) << 12;  // Position
  raw |= (std::uint64_t{1234} & 0x3FFF) << 34;     // Velocity
  raw |= (std::uint64_t(-2) & 0xFFFF) << 48;       // Pressure
  std::array<std::uint8_t, 8> d{};
  for (int i = 0; i < 8; ++i) d[i] = static_cast<std::uint8_t>(raw >> (8 * i));
  EXPECT_EQ(m->find_signal("AliveCounter")->raw_unsigned(bytes(d)), 5u);
  EXPECT_DOUBLE_EQ(m->find_signal("Position")->physical(bytes(d)), -1000 * 1e-7);
  EXPECT_DOUBLE_EQ(m->find_signal("Velocity")->physical(bytes(d)), 1234 * 1e-4);
  EXPECT_DOUBLE_EQ(m->find_signal("Pressure")->physical(bytes(d)), -2000.0);
}

TEST(Dbc, DecodeLikeCantools) {
  const Message* m = test_dbc().find(0x180);
  ASSERT_NE(m, nullptr);
  Frame f;
  ASSERT_EQ(parse_candump_line("(1797104919.000300) vcan0 180#0021E80318FC1300", f).kind,
            LineKind::frame);
  const std::string out = decode_frame("(1797104919.000300) vcan0 180#0021E80318FC1300\n", f, *m);
  EXPECT_EQ(out,
            "(1797104919.000300) vcan0 180#0021E80318FC1300 ::\n"
            "COMMAND(\n"
            "    Crc: 0,\n"
            "    AliveCounter: 1,\n"
            "    SensorCounter: 2,\n"
            "    ValveVoltage: 0.5 V,\n"
            "    ImContribution: -0.5 V,\n"
            "    ControllerState: 3,\n"
            "    Saturated: 1,\n"
            "    AwHeld: 0\n"
            ")");
}

TEST(Dbc, MalformedLinesAreReportedNotFatal) {
  const Dbc db = parse_dbc(
      "BO_ 256 A: 8 X\n"
      " SG_ Good : 0|8@1+ (1,0) [0|255] \"\" Y\n"
      " SG_ NoLen : 8|@1+ (1,0) [0|255] \"\" Y\n"
      " SG_ BadOrder : 8|4@2+ (1,0) [0|15] \"\" Y\n"
      " SG_ BadSign : 8|4@1* (1,0) [0|15] \"\" Y\n"
      " SG_ BadScale : 8|4@1+ (1;0) [0|15] \"\" Y\n"
      " SG_ Unterminated : 8|4@1+ (1,0) [0|15] \"V Y\n"
      " SG_ TooLong : 8|65@1+ (1,0) [0|15] \"\" Y\n"
      "BO_ 4096 B: 8 X\n"
      " SG_ Orphan : 0|8@1+ (1,0) [0|255] \"\" Y\n"
      "BO_ 257 : 8 X\n");
  ASSERT_EQ(db.messages.size(), 1u);
  EXPECT_EQ(db.messages[0].signals.size(), 1u);
  ASSERT_EQ(db.errors.size(), 9u);
  EXPECT_EQ(db.errors[0].line, 3u);
  EXPECT_EQ(db.errors[0].reason, "SG_: bad length (1..64)");
  EXPECT_EQ(db.errors[1].reason, "SG_: byte order must be 0 or 1");
  EXPECT_EQ(db.errors[2].reason, "SG_: sign must be + or -");
  EXPECT_EQ(db.errors[3].reason, "SG_: bad (factor,offset)");
  EXPECT_EQ(db.errors[4].reason, "SG_: bad \"unit\"");
  EXPECT_EQ(db.errors[5].reason, "SG_: bad length (1..64)");
  EXPECT_EQ(db.errors[6].reason, "BO_: standard identifier above 0x7FF");
  EXPECT_EQ(db.errors[7].reason, "SG_ outside a BO_ block");
  EXPECT_EQ(db.errors[8].reason, "BO_: missing message name");
}

TEST(Dbc, LineParsersOnTruncatedInputNeverCrash) {
  const std::string sg =
      " SG_ Nibble m12 : 19|4@0- (0.5,-1e-3) [-5|3] \"unit\" Firmware,Supervisor";
  for (std::size_t n = 0; n <= sg.size(); ++n) (void)parse_sg_line(std::string_view(sg.data(), n));
  auto s = parse_sg_line(sg);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->mux_id, 12u);
  EXPECT_DOUBLE_EQ(s->offset, -1e-3);
  const std::string bo = "BO_ 2566848513 MOTO_EXT: 8 Plant";
  for (std::size_t n = 0; n <= bo.size(); ++n) (void)parse_bo_line(std::string_view(bo.data(), n));
  const std::string text = "BO_ 1 A: 8 X\n SG_ S : 0|8@1+ (1,0) [0|1] \"x\" Y\nCM_ \"unterminated";
  for (std::size_t n = 0; n <= text.size(); ++n) (void)parse_dbc(std::string_view(text.data(), n));
}

#ifdef IMPTRACK_PROJECT_DBC
// The project's own DBC (written by the lead) parses cleanly and has the counters the latency
// pairing looks up by name.
TEST(Dbc, ProjectDbc) {
  if (!std::ifstream(IMPTRACK_PROJECT_DBC))
    GTEST_SKIP() << IMPTRACK_PROJECT_DBC << " does not exist yet";
  const Dbc db = load_dbc(IMPTRACK_PROJECT_DBC);
  EXPECT_TRUE(db.errors.empty()) << db.errors.front().line << ": " << db.errors.front().reason;
  for (std::uint32_t id :
       {0x070u, 0x071u, 0x101u, 0x180u, 0x6F0u}) {  // SYNC, REFERENCE, SENSOR, COMMAND, STATUS
    const Message* m = db.find(id);
    ASSERT_NE(m, nullptr) << std::hex << id;
    EXPECT_NE(m->find_signal("AliveCounter"), nullptr) << m->name;
  }
  const Signal* echo = db.find(0x180)->find_signal("SensorCounter");
  ASSERT_NE(echo, nullptr);
  EXPECT_EQ(echo->start_bit, 12u);
  EXPECT_EQ(echo->length, 4u);
}
#endif
