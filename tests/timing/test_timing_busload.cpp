// Bus-load bit counts against frames worked out by hand. Bit strings are SOF .. last CRC bit,
// unstuffed, then with the stuff bits marked; CRC-15 values were obtained by polynomial long
// division (x^15+x^14+x^10+x^8+x^7+x^4+x^3+1) and are checked here independently of can_crc15.
#include <gtest/gtest.h>

#include <string>

#include "imptrack/timing/analyzer.hpp"
#include "imptrack/timing/busload.hpp"
#include "imptrack/timing/candump.hpp"

using namespace imptrack::timing;

namespace {
Frame frame(std::string_view line) {
  Frame f;
  EXPECT_EQ(parse_candump_line(line, f).kind, LineKind::frame) << line;
  return f;
}
std::string bit_string(const std::vector<std::uint8_t>& v) {
  std::string s;
  for (auto b : v) s.push_back(b ? '1' : '0');
  return s;
}
// Reference stuffing on a string: inserts the complement after 5 equal bits.
std::string stuffed(const std::string& bits) {
  std::string out;
  char prev = 0;
  int run = 0;
  for (char b : bits) {
    out.push_back(b);
    run = (b == prev) ? run + 1 : 1;
    prev = b;
    if (run == 5) {
      prev = b == '0' ? '1' : '0';
      out.push_back(prev);
      run = 1;
    }
  }
  return out;
}
}  // namespace

// ID 0x000, DLC 0: SOF, 11 ID bits, RTR, IDE, r0 and DLC are all 0 (19 bits); the CRC of an
// all-zero message is 0 (15 bits). 34 zeros: a stuff bit '1' after every 5 zeros -> the stuff
// bit does not start a run of the following zeros, so 6 stuff bits (after zeros 5,10,...,30).
// 34 + 6 + 10 (CRC del, ACK, ACK del, EOF) + 3 (IFS) = 53 bits.
TEST(BusLoad, AllZeroFrameByHand) {
  Frame f = frame("(1.0) vcan0 000#");
  auto bits = classic_stuffable_bits(f);
  EXPECT_EQ(bit_string(bits), std::string(34, '0'));
  EXPECT_EQ(count_stuff_bits(bits), 6u);
  FrameBits b = exact_frame_bits(f);
  EXPECT_EQ(b.stuff, 6u);
  EXPECT_EQ(b.total(), 53u);
  EXPECT_EQ(worst_frame_bits(f).total(), 55u);  // 47 + floor(33/4)
}

// Maximal stuffing density: ID 0x000, DLC 8, data 3C x 8.
//   SOF+ID+RTR+IDE+r0 = 15 zeros -> stuff '1' after zeros 5, 10, 15 (3 stuff bits)
//   DLC 1000: the '1' continues the run of the last stuff bit (run 2), then 000 (run 3)
//   data 00111100 00111100 ...: "00" completes 5 zeros -> stuff '1'; "1111" makes 5 ones with
//   that stuff bit -> stuff '0'; the next "0000" (end of one byte, start of the next) makes 5
//   zeros with it -> stuff '1'; ... a stuff bit after data bits 2, 6, 10, ..., 62: 16 in all.
//   The last two data bits "00" follow a stuff '0' (run 3); the CRC 100001110001101 has no run
//   of 5 with them, so it adds no stuff bit.
// Total stuff 3 + 16 = 19; bits 98 + 19 + 13 = 130 (the worst-case bound is 135).
TEST(BusLoad, MaximalDensityStuffingFrameByHand) {
  Frame f = frame("(1.0) vcan0 000#3C3C3C3C3C3C3C3C");
  auto bits = classic_stuffable_bits(f);
  const std::string expected_unstuffed =
      "0"
      "00000000000"
      "0"
      "0"
      "0"
      "1000"
      "00111100001111000011110000111100001111000011110000111100"
      "00111100"
      "100001110001101";
  EXPECT_EQ(bit_string(bits), expected_unstuffed);
  EXPECT_EQ(can_crc15(std::vector<std::uint8_t>(bits.begin(), bits.end() - 15)), 0b100001110001101);
  EXPECT_EQ(stuffed(expected_unstuffed),
            "00000100000100000110000011111000001111100000111110000011111000001111100000111110000011"
            "1110000011111000100001110001101");
  EXPECT_EQ(count_stuff_bits(bits), 19u);
  EXPECT_EQ(exact_frame_bits(f).total(), 130u);
}

// The worst case of the formula: 8n + 47 + floor((34 + 8n - 1)/4), extended 8n + 67 + floor((54 +
// 8n - 1)/4).
TEST(BusLoad, WorstCaseFormula) {
  EXPECT_EQ(classic_worst_case_bits(8, false), 135u);
  EXPECT_EQ(classic_worst_case_bits(0, false), 55u);
  EXPECT_EQ(classic_worst_case_bits(8, true), 160u);
  EXPECT_EQ(classic_worst_case_bits(0, true), 80u);
  EXPECT_EQ(worst_frame_bits(frame("(1.0) vcan0 101#0011223344556677")).total(), 135u);
  EXPECT_EQ(worst_frame_bits(frame("(1.0) vcan0 18FF0001#0011223344556677")).total(), 160u);
  EXPECT_EQ(worst_frame_bits(frame("(1.0) vcan0 123#R8")).total(), 55u);  // no data field
}

// A stuff bit after the very last CRC bit: ID 0x100, DLC 1, data 0x0F, CRC 110110010100000:
// two stuff bits in the run of 14 zeros (8 ID bits, RTR, IDE, r0, DLC "000"), one where the
// data's "1111" meets the CRC's "11", and one after the CRC's final "00000": the stream ends in
// five zeros, so the transmitter inserts a '1' before the CRC delimiter. 42 + 4 + 13 = 59.
TEST(BusLoad, StuffBitAfterTheLastCrcBit) {
  Frame f = frame("(1.0) vcan0 100#0F");
  auto bits = classic_stuffable_bits(f);
  EXPECT_EQ(bit_string(bits),
            "0"
            "00100000000"
            "000"
            "0001"
            "00001111"
            "110110010100000");
  EXPECT_EQ(count_stuff_bits(bits, true), 4u);
  EXPECT_EQ(count_stuff_bits(bits, false), 3u);
  EXPECT_EQ(exact_frame_bits(f).total(), 42u + 4u + 13u);
}

// Sensor-like frame of the SIL: ID 0x101, 8 bytes 00 01 00 00 00 00 00 00, CRC 100100111000010.
// 98 unstuffed bits; the long zero runs give one '1' per 5 zeros (the stuffed string below):
// 13 stuff bits, 98 + 13 + 13 = 124.
TEST(BusLoad, SensorFrame) {
  Frame f = frame("(1.0) vcan0 101#0001000000000000");
  auto bits = classic_stuffable_bits(f);
  EXPECT_EQ(bit_string(bits),
            "0"
            "00100000001"
            "000"
            "1000"
            "00000000"
            "00000001"
            "000000000000000000000000000000000000000000000000"
            "100100111000010");
  EXPECT_EQ(stuffed(bit_string(bits)),
            "00010000010010001000001000001000001000100000100000100000100000100000100000100000100000"
            "1000001000100100111000010");
  EXPECT_EQ(exact_frame_bits(f).total(), 124u);
}

// Extended frame 18FF0001#DEADBEEF: base ID 0x63F, SRR 1, IDE 1, extension 0x30001, RTR 0, r1 r0,
// DLC 0100, 32 data bits, CRC 111000111110000: 86 unstuffed bits, 9 stuff bits -> 86 + 9 + 13 =
// 108.
TEST(BusLoad, ExtendedFrame) {
  Frame f = frame("(1.0) vcan0 18FF0001#DEADBEEF");
  auto bits = classic_stuffable_bits(f);
  EXPECT_EQ(bit_string(bits),
            "0"
            "11000111111"
            "1"
            "1"
            "110000000000000001"
            "0"
            "00"
            "0100"
            "11011110101011011011111011101111"
            "111000111110000");
  EXPECT_EQ(stuffed(bit_string(bits)),
            "01100011111011111000001000001000001010000100110111101010110110111110011101111101100011"
            "111000001");
  EXPECT_EQ(count_stuff_bits(bits), 9u);
  EXPECT_EQ(exact_frame_bits(f).total(), 108u);
}

// A 0x55 payload alternates bits: ID 0x555 DLC 1: 2 stuff bits only, one after the five zeros
// RTR, IDE, r0, DLC "00" and one where the payload's last '1' meets the CRC's "1111"
// -> 42 + 2 + 13 = 57.
TEST(BusLoad, AlternatingPayload) {
  Frame f = frame("(1.0) vcan0 555#55");
  EXPECT_EQ(exact_frame_bits(f).stuff, 2u);
  EXPECT_EQ(exact_frame_bits(f).total(), 57u);
}

// CAN FD, 123##1 + 8 bytes 11..88, BRS set.
//   arbitration: SOF + 11 ID + RRS + IDE + FDF + res + BRS = 17 bits, no stuff bit (ID 00100100011
//   then 0 0 1 0 1), + ACK, ACK del, 7 EOF, 3 IFS = 12 -> 29 bits at the nominal rate.
//   data: ESI 0 + DLC 1000 + 64 data bits = 69 bits with 1 dynamic stuff bit (DLC "000" + the
//   first data bits "000" of 0x11 make a run of 5), + stuff count 4 + CRC-17 + 6 fixed stuff
//   bits + CRC delimiter = 28 -> 69 + 1 + 28 = 98 bits at the data rate.
TEST(BusLoad, CanFdWithBitRateSwitch) {
  Frame f = frame("(1.0) vcan0 123##11122334455667788");
  FrameBits b = exact_frame_bits(f);
  EXPECT_EQ(b.arbitration, 29u);
  EXPECT_EQ(b.data, 98u);
  BusConfig bus{500'000, 2'000'000};
  EXPECT_DOUBLE_EQ(frame_time_s(b, f, bus), 29 / 500e3 + 98 / 2e6);
  // Without BRS the whole frame runs at the nominal rate.
  Frame g = frame("(1.0) vcan0 123##01122334455667788");
  EXPECT_DOUBLE_EQ(frame_time_s(exact_frame_bits(g), g, bus), 127 / 500e3);
  // 64 bytes of 0xAA: CRC-21 and 7 fixed stuff bits: data tail 4 + 21 + 7 + 1 = 33. The eleven
  // ones of ID 0x7FF give 2 stuff bits in the arbitration phase; in the data phase DLC "1111"
  // and the first data bit '1' give 1, the alternating payload none: 517 + 1 + 33 = 551.
  Frame h = frame("(1.0) vcan0 7FF##1" + std::string(128, 'A'));
  FrameBits hb = exact_frame_bits(h);
  EXPECT_EQ(hb.arbitration, 17u + 2u + 12u);
  EXPECT_EQ(hb.data, 551u);
}

TEST(BusLoad, CanFdWorstCase) {
  // Standard ID, 8 bytes: dynamic region 17 + 5 + 64 = 86 bits -> floor(84/4) = 21 stuff bits,
  // floor(15/4) = 3 of them in the arbitration phase.
  Frame f = frame("(1.0) vcan0 123##10000000000000000");
  FrameBits w = worst_frame_bits(f);
  EXPECT_EQ(w.arbitration, 17u + 3u + 12u);
  EXPECT_EQ(w.data, 69u + 18u + 28u);
  FrameBits e = exact_frame_bits(f);
  EXPECT_LE(e.arbitration, w.arbitration);
  EXPECT_LE(e.data, w.data);
}

// Exact never exceeds the worst case, over many pseudo-random frames.
TEST(BusLoad, ExactIsBoundedByWorstCase) {
  std::uint32_t x = 1;
  auto next = [&] { return x = x * 1664525u + 1013904223u; };
  for (int i = 0; i < 20000; ++i) {
    Frame f;
    f.extended = next() & 1;
    f.id = f.extended ? (next() & kCanEffMask) : (next() & kCanSffMask);
    f.len = static_cast<std::uint8_t>(next() % 9);
    f.dlc = f.len;
    for (int k = 0; k < f.len; ++k)
      f.data[k] = static_cast<std::uint8_t>((next() >> 13) & (next() & 1 ? 0x00 : 0xFF));
    ASSERT_LE(exact_frame_bits(f).total(), worst_frame_bits(f).total());
    ASSERT_GE(exact_frame_bits(f).total(), worst_frame_bits(f).total() - worst_frame_bits(f).stuff);
  }
}

// Utilisation and maximum control rate over a log: 3 frames of 8 bytes per 1 ms cycle at 500
// kbit/s.
TEST(BusLoad, UtilisationAndMaxControlRate) {
  AnalyzerConfig cfg;
  Analyzer an(cfg);
  std::uint64_t no = 0;
  for (int k = 0; k < 1000; ++k) {
    char line[128];
    const long long us = 1000LL * k;
    std::snprintf(line, sizeof line, "(1797104919.%06lld) vcan0 000#", us);
    an.add_line(line, ++no);
    std::snprintf(line, sizeof line, "(1797104919.%06lld) vcan0 101#0001000000000000", us + 10);
    an.add_line(line, ++no);
  }
  auto r = an.report();
  const auto& b = r["bus_load"];
  EXPECT_DOUBLE_EQ(b["bitrate"].get<double>(), 500000.0);
  EXPECT_NEAR(b["per_id_percent"]["0x0"].get<double>(), 100.0 * 53 * 1000 / 500000, 1e-9);
  EXPECT_NEAR(b["per_id_percent_worst_case"]["0x0"].get<double>(), 100.0 * 55 * 1000 / 500000,
              1e-9);
  // The sensor frame's exact length varies with the alive counter byte; here it is constant.
  EXPECT_NEAR(b["per_id_percent"]["0x101"].get<double>(), 100.0 * 124 * 1000 / 500000, 1e-9);
  EXPECT_NEAR(b["total_percent"].get<double>(), 100.0 * (53 + 124) * 1000 / 500000, 1e-9);
  EXPECT_NEAR(b["total_percent_worst_case"].get<double>(), 100.0 * (55 + 135) * 1000 / 500000,
              1e-9);
  EXPECT_NEAR(b["control_rate_hz"].get<double>(), 1000.0, 1e-9);
  // 0.70 * 500000 / (55 + 135) bits per cycle
  EXPECT_NEAR(b["max_control_rate_hz"].get<double>(), 0.70 * 500000 / 190, 1e-6);
  EXPECT_NEAR(b["max_control_rate_hz_actual_stuffing"].get<double>(), 0.70 * 500000 / 177, 1e-6);
}

// Busiest window: 1000 frames of 53 bits (0x000, no data: 106 us at 500 kbit/s) at 1 ms, then
// 1000 at 0.5 ms. The busiest 1 s ends at the last frame: (0.4995 s, 1.4995 s] holds 500 + 1000
// frames = 159 ms of bus time, 15.9 %; the busiest 0.1 s lies in the dense part: 200 frames,
// 21.2 ms, 21.2 %. The average over the log is lower than both.
TEST(BusLoad, BusiestWindow) {
  AnalyzerConfig cfg;
  cfg.load_windows_s = {1.0, 0.1};
  Analyzer an(cfg);
  std::uint64_t no = 0;
  auto add = [&](long long us) {
    char line[96];
    std::snprintf(line, sizeof line, "(%lld.%06lld) vcan0 000#", 1797104919LL + us / 1000000,
                  us % 1000000);
    an.add_line(line, ++no);
  };
  for (int k = 0; k < 1000; ++k) add(1000LL * k);
  for (int j = 0; j < 1000; ++j) add(1000000LL + 500LL * j);
  const auto r = an.report();
  const auto& w = r["bus_load"]["busiest_window"];
  ASSERT_EQ(w.size(), 2u);
  EXPECT_DOUBLE_EQ(w[0]["window_s"].get<double>(), 1.0);
  EXPECT_NEAR(w[0]["percent"].get<double>(), 15.9, 1e-9);
  EXPECT_EQ(w[0]["frames"].get<std::uint64_t>(), 1500u);
  EXPECT_NEAR(w[0]["end_timestamp"].get<double>(), 1797104919.0 + 1.4995, 1e-6);
  EXPECT_NEAR(w[0]["percent_worst_case"].get<double>(), 100.0 * 1500 * 55 / 500000.0, 1e-9);
  EXPECT_FALSE(w[0]["log_shorter_than_window"].get<bool>());
  EXPECT_NEAR(w[1]["percent"].get<double>(), 21.2, 1e-9);
  EXPECT_EQ(w[1]["frames"].get<std::uint64_t>(), 200u);
  EXPECT_LT(r["bus_load"]["total_percent"].get<double>(), 15.9);
}

// A timestamp going backwards is counted with its largest step and warned about.
TEST(BusLoad, TimestampStepsBackAreReported) {
  Analyzer an(AnalyzerConfig{});
  an.add_line("(1797104919.010000) vcan0 101#00", 1);
  an.add_line("(1797104919.003900) vcan0 180#00", 2);
  an.add_line("(1797104919.020000) vcan0 101#00", 3);
  an.add_line("(1797104919.019000) vcan0 180#00", 4);
  const auto r = an.report();
  EXPECT_EQ(r["timestamp_inversions"].get<std::uint64_t>(), 2u);
  EXPECT_DOUBLE_EQ(r["timestamp_max_step_back_us"].get<double>(), 6100.0);
  EXPECT_EQ(r["timestamp_max_step_back_line"].get<std::uint64_t>(), 2u);
  ASSERT_EQ(r["warnings"].size(), 1u);
  EXPECT_NE(r["warnings"][0].get<std::string>().find("by up to 6100.0 us (line 2)"),
            std::string::npos);
}
