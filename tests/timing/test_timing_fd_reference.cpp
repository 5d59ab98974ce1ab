// exact_frame_bits / encode_frame / worst_frame_bits against the independent reference encoder
// (can_reference_encoder.hpp) over 10^6 random frames, hand-worked CAN FD frames, and the FD worst
// case against an exhaustive search over every payload.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <random>
#include <string>

#include "can_reference_encoder.hpp"
#include "imptrack/timing/busload.hpp"
#include "imptrack/timing/candump.hpp"

using namespace imptrack::timing;
namespace ref = imptrack::timing::reference;

namespace {

bool same_bits(const WireFrame& w, const std::string& ref_wire) {
  if (w.bits.size() != ref_wire.size()) return false;
  for (std::size_t i = 0; i < ref_wire.size(); ++i)
    if ((w.bits[i] ? '1' : '0') != ref_wire[i]) return false;
  return true;
}

std::string wire_string(const WireFrame& w) {
  std::string s;
  for (auto b : w.bits) s += b ? '1' : '0';
  return s;
}

Frame parse(std::string_view line) {
  Frame f;
  EXPECT_EQ(parse_candump_line(line, f).kind, LineKind::frame) << line;
  return f;
}

ref::RefFrame to_ref(const Frame& f) {
  ref::RefFrame r;
  r.fd = f.fd;
  r.extended = f.extended;
  r.remote = f.remote;
  r.brs = (f.fd_flags & kCanFdBrs) != 0;
  r.esi = (f.fd_flags & kCanFdEsi) != 0;
  r.id = f.id;
  r.dlc = f.dlc;
  const unsigned n =
      f.fd ? ref::fd_bytes_for_dlc(f.dlc) : (f.remote ? 0u : std::min<unsigned>(f.dlc, 8));
  r.data.assign(f.data.begin(), f.data.begin() + n);
  return r;
}

// Random frames biased towards long runs of equal bits (the cases that exercise stuffing).
struct FrameGen {
  std::mt19937_64 rng{20260514};
  std::uint8_t byte() {
    switch (rng() % 6) {
      case 0: return 0x00;
      case 1: return 0xFF;
      case 2: return static_cast<std::uint8_t>(0x0F << (rng() % 5));
      case 3: return rng() & 1 ? 0x3C : 0xC3;
      default: return static_cast<std::uint8_t>(rng());
    }
  }
  Frame next() {
    Frame f;
    f.fd = rng() & 1;
    f.extended = (rng() % 3) == 0;
    const std::uint32_t mask = f.extended ? kCanEffMask : kCanSffMask;
    switch (rng() % 4) {
      case 0: f.id = 0; break;
      case 1: f.id = mask; break;
      default: f.id = static_cast<std::uint32_t>(rng()) & mask;
    }
    if (f.fd) {
      f.dlc = static_cast<std::uint8_t>(rng() % 16);
      f.len = fd_dlc_to_len(f.dlc);
      f.fd_flags = static_cast<std::uint8_t>(rng() % 4);  // BRS, ESI on/off
    } else {
      f.remote = (rng() % 8) == 0;
      f.dlc = static_cast<std::uint8_t>(rng() % 16);  // 9..15: len8_dlc, 8 bytes
      f.len = f.remote ? f.dlc : std::min<std::uint8_t>(f.dlc, 8);
      if (f.remote && f.dlc > 8) f.dlc = f.len = 8;
    }
    const unsigned n = f.remote ? 0u : f.len;
    for (unsigned i = 0; i < n; ++i) f.data[i] = byte();
    return f;
  }
};

}  // namespace

// 10^6 random frames (classic and FD, every DLC, standard and extended, remote, BRS and ESI on
// and off): bit counts, phase split, stuff bits, CRC and the whole wire bit stream agree with
// the reference encoder; exact never exceeds the worst case, in bits and in time.
// Under AddressSanitizer (the host-asan build, whose job is memory errors) 10^5 frames: 10^6
// take 40 s of CPU there against 5 s in the optimised build.
#if defined(__SANITIZE_ADDRESS__)
constexpr int kFrames = 100'000;
#else
constexpr int kFrames = 1'000'000;
#endif
TEST(FdReference, MillionRandomFramesZeroMismatches) {
  FrameGen gen;
  const BusConfig bus{500'000, 2'000'000};
  int mismatches = 0, fd = 0, brs = 0, ext = 0;
  std::array<int, 16> fd_dlcs{};
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < kFrames; ++i) {
    const Frame f = gen.next();
    const ref::RefResult r = ref::encode(to_ref(f));
    const FrameBits b = exact_frame_bits(f);
    const WireFrame w = encode_frame(f);
    const bool ok = b.total() == r.wire.size() && b.arbitration == r.nominal_bits &&
                    b.data == r.data_bits && b.stuff == r.dynamic_stuff && w.crc == r.crc &&
                    same_bits(w, r.wire) && w.data_end - w.data_begin == r.data_bits;
    if (!ok && ++mismatches <= 5) {
      ADD_FAILURE() << "frame " << i << " fd=" << f.fd << " ext=" << f.extended
                    << " id=" << std::hex << f.id << std::dec << " dlc=" << int(f.dlc)
                    << " flags=" << int(f.fd_flags) << ": exact " << b.arbitration << "+" << b.data
                    << " stuff " << b.stuff << " crc " << w.crc << "; reference " << r.nominal_bits
                    << "+" << r.data_bits << " stuff " << r.dynamic_stuff << " crc " << r.crc
                    << "\n  wire " << wire_string(w) << "\n  ref  " << r.wire;
    }
    const FrameBits wc = worst_frame_bits(f);
    if (b.total() > wc.total() ||
        frame_time_s(b, f, bus) > frame_time_s(wc, f, bus) * (1 + 1e-12)) {
      if (++mismatches <= 5) ADD_FAILURE() << "frame " << i << " exceeds the worst case";
    }
    fd += f.fd;
    ext += f.extended;
    brs += f.fd && (f.fd_flags & kCanFdBrs);
    if (f.fd) ++fd_dlcs[f.dlc];
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%d frames (%d FD, %d with BRS, %d extended) in %.2f s: %d mismatches\n", kFrames, fd,
              brs, ext, s, mismatches);
  EXPECT_EQ(mismatches, 0);
  for (int d = 0; d < 16; ++d) EXPECT_GT(fd_dlcs[d], 1000) << "FD DLC " << d << " under-sampled";
  EXPECT_GT(brs, kFrames / 5);
  EXPECT_GT(ext, kFrames / 5);
}

// 123##1 + 11 22 33 44 55 66 77 88 with BRS, by hand, every bit:
//   SOF ID 00100100011 RRS IDE FDF res BRS = 0 00100100011 0 0 1 0 1      (17 bits, no stuff bit)
//   ESI 0, DLC 1000, data 00010001 00100010 ... 10001000: the DLC's "000" and the first "00" of
//   0x11 are a run of 5 zeros -> a stuff bit '1' after data bit 2; no other run of 5 in the
//   payload (0x77 0x88 give "1111" at most) -> dynamic stuff count 1, field 0011 (Gray 001,
//   parity 1). Then fixed stuff bit (complement of the last data bit 0 -> 1), stuff count 0011,
//   fixed stuff bit, CRC-17 with a fixed stuff bit after every 4th bit, CRC delimiter.
TEST(FdReference, HandWorkedFrameWithBitRateSwitch) {
  Frame f = parse("(1.0) vcan0 123##11122334455667788");
  const WireFrame w = encode_frame(f);
  const std::string s = wire_string(w);
  EXPECT_EQ(s.substr(0, 17),
            "0"
            "00100100011"
            "0"
            "0"
            "1"
            "0"
            "1");
  EXPECT_EQ(s.substr(17, 1 + 4 + 1),
            "0"
            "1000"
            "0");
  EXPECT_EQ(s.substr(23, 8),
            "0"
            "1"
            "0"
            "1"
            "000"
            "1");  // data bit 2, the stuff '1', then the rest of 0x11
  EXPECT_EQ(w.dynamic_stuff, 1u);
  EXPECT_EQ(fd_stuff_count_field(1), 0b0011);
  // After the 64 data bits (+1 stuff): fixed stuff bit, stuff count, fixed stuff bit.
  const std::size_t crc_field = 17 + 69 + 1;
  EXPECT_EQ(s.substr(crc_field, 6),
            "1"
            "0011"
            "0");
  EXPECT_EQ(w.data_begin, 17u);
  EXPECT_EQ(w.data_end - w.data_begin, 98u);  // 69 + 1 + 28
  EXPECT_EQ(s.size(), 17u + 98u + 12u);
  EXPECT_EQ(s.substr(s.size() - 12), std::string(12, '1'));
  // The CRC-17 computed by polynomial long division (x^17+x^16+x^14+x^13+x^11+x^6+x^4+x^3+x+1,
  // register starting at 1 0...0) over the 70 stuffed bits SOF..data and the stuff count 0011.
  EXPECT_EQ(w.crc, ref::long_division_crc(s.substr(0, 17 + 70) + "0011", 0x3685B, 17, 1u << 16));
  const FrameBits b = exact_frame_bits(f);
  EXPECT_EQ(b.arbitration, 29u);
  EXPECT_EQ(b.data, 98u);
  EXPECT_DOUBLE_EQ(frame_time_us(b, f, BusConfig{500'000, 2'000'000}),
                   29 / 0.5 + 98 / 2.0);  // 107 us
}

// A stuff bit due after the last data bit is not sent: the fixed stuff bit (the same value)
// replaces it. 000##0 + E0 (no BRS), by hand:
//   SOF + ID 00000000000 + RRS + IDE = 14 zeros -> stuff '1' after zeros 5 and 10 (a stuff bit
//   of the other value starts a run of its own, so the next stuff bit needs 5 more zeros):
//   00000 1 00000 1 0000; FDF '1'; res, BRS, ESI and DLC "00" are 5 zeros -> stuff '1' (after
//   BRS: data phase); DLC "01"; data 11100000: the DLC's last '1' + "111" is a run of 4, then
//   "00000" is a run of 5 ending on the last data bit: no dynamic stuff bit, the fixed stuff bit
//   '1' follows. 3 dynamic stuff bits: stuff count Gray 010, parity 1.
//   Bits: 30 + 3 dynamic stuff, + 28 (stuff count, CRC-17, 6 fixed stuff bits, CRC delimiter)
//   + 12 = 73; nominal: 17 + 2 stuff bits before BRS + 12 = 31.
TEST(FdReference, StuffBitDueAfterLastDataBitIsReplacedByTheFixedStuffBit) {
  Frame f = parse("(1.0) vcan0 000##0E0");
  const WireFrame w = encode_frame(f);
  const std::string s = wire_string(w);
  EXPECT_EQ(s.substr(0, 16),
            "00000"
            "1"
            "00000"
            "1"
            "0000");
  EXPECT_EQ(s.substr(16, 9),
            "1"
            "00000"
            "1"
            "01");
  EXPECT_EQ(s.substr(25, 8), "11100000");  // no dynamic stuff bit after the last five zeros
  EXPECT_EQ(s.substr(33, 1), "1");         // the fixed stuff bit
  EXPECT_EQ(s.substr(34, 4), "0101");      // stuff count: Gray(3) = 010, parity 1
  EXPECT_EQ(w.dynamic_stuff, 3u);
  EXPECT_EQ(w.data_begin, 19u);
  const FrameBits b = exact_frame_bits(f);
  EXPECT_EQ(b.stuff, 3u);
  EXPECT_EQ(b.total(), 73u);
  EXPECT_EQ(b.arbitration, 31u);
  EXPECT_EQ(b.data, 42u);
}

// Extended FD frame: the arbitration phase is SOF, base ID, SRR, IDE, ID extension, RRS, FDF,
// res, BRS = 36 bits. 1FFFFFFF##1 (no data, BRS), by hand: SOF 0 and 31 ones (base ID 7FF, SRR,
// IDE, 18 ones of the extension): a stuff '0' after ones 5, 10, 15, 20, 25, 30 (6 bits, before
// BRS); RRS 0, FDF 1, res 0, BRS 1; ESI 0 and DLC 0000 are 5 zeros ending on the last bit of the
// dynamic region: no stuff bit. Nominal 36 + 6 + 12 = 54, data 5 + 28 = 33.
TEST(FdReference, ExtendedFrameArbitrationPhase) {
  Frame f = parse("(1.0) vcan0 1FFFFFFF##1");
  const WireFrame w = encode_frame(f);
  const std::string s = wire_string(w);
  EXPECT_EQ(s.substr(0, 13),
            "0"
            "11111"
            "0"
            "11111"
            "0");
  EXPECT_EQ(s.substr(37, 6),
            "1"
            "0"
            "1"
            "0"
            "1"
            "0");  // one 31, RRS, FDF, res, BRS, ESI
  EXPECT_EQ(w.dynamic_stuff, 6u);
  const FrameBits b = exact_frame_bits(f);
  EXPECT_EQ(b.arbitration, 54u);
  EXPECT_EQ(b.data, 33u);
  EXPECT_EQ(w.data_begin, 42u);
  // Worst case: floor((36 - 2) / 4) = 8 stuff bits before BRS.
  EXPECT_EQ(worst_frame_bits(f).arbitration, 36u + 8u + 12u);
}

TEST(FdReference, StuffCountGrayCodeAndParity) {
  // count mod 8 -> Gray code -> even parity (ISO 11898-1:2015 table)
  const unsigned want[8] = {0b0000, 0b0011, 0b0110, 0b0101, 0b1100, 0b1111, 0b1010, 0b1001};
  for (unsigned c = 0; c < 16; ++c) EXPECT_EQ(fd_stuff_count_field(c), want[c % 8]) << c;
}

// The worst case bounds every payload: the largest number of dynamic stuff bits over all IDs,
// BRS/ESI values and payloads of each DLC, found by dynamic programming over the bit sequence
// (state: value and length of the current run), never exceeds fd_worst_case_bits, overall and
// in the arbitration phase. The bound ignores the fixed bits (FDF, res, the DLC) that break the
// densest pattern: it exceeds the true maximum by at most 3 bits (printed per DLC).
TEST(FdReference, WorstCaseBoundsAnExhaustiveSearch) {
  for (bool extended : {false, true}) {
    for (unsigned dlc = 0; dlc < 16; ++dlc) {
      // -1 = free bit; otherwise the fixed value.
      std::vector<int> bits{0};
      for (int k = 0; k < (extended ? 11 + 2 + 18 : 11); ++k) bits.push_back(-1);
      if (extended) bits[12] = bits[13] = 1;  // SRR, IDE
      bits.push_back(0);                      // RRS
      if (!extended) bits.push_back(0);       // IDE
      bits.push_back(1);                      // FDF
      bits.push_back(0);                      // res
      bits.push_back(-1);                     // BRS
      const std::size_t arb = bits.size();
      bits.push_back(-1);  // ESI
      for (int k = 3; k >= 0; --k) bits.push_back((dlc >> k) & 1);
      for (unsigned k = 0; k < 8 * ref::fd_bytes_for_dlc(dlc); ++k) bits.push_back(-1);
      // best[v][run] = (max total stuff, max arbitration stuff) reachable; -1 unreachable.
      struct Best {
        int total = -1, arb = -1;
      };
      std::array<std::array<Best, 6>, 2> best{};
      best[0][1] = {0, 0};  // after SOF
      for (std::size_t i = 1; i < bits.size(); ++i) {
        std::array<std::array<Best, 6>, 2> nb{};
        for (int v = 0; v < 2; ++v)
          for (int run = 1; run <= 5; ++run) {
            const Best cur = best[v][run];
            if (cur.total < 0) continue;
            for (int b = 0; b < 2; ++b) {
              if (bits[i] >= 0 && bits[i] != b) continue;
              int nrun = b == v ? run + 1 : 1;
              Best nx = cur;
              int nv = b;
              if (nrun == 5 && i + 1 < bits.size()) {  // stuff bit, starting a run of its own
                ++nx.total;
                if (i + 1 < arb) ++nx.arb;
                nv = 1 - b;
                nrun = 1;
              }
              Best& t = nb[nv][nrun];
              t.total = std::max(t.total, nx.total);
              t.arb = std::max(t.arb, nx.arb);
            }
          }
        best = nb;
      }
      int max_total = 0, max_arb = 0;
      for (auto& row : best)
        for (auto& c : row)
          max_total = std::max(max_total, c.total), max_arb = std::max(max_arb, c.arb);
      const FrameBits w = fd_worst_case_bits(ref::fd_bytes_for_dlc(dlc), extended);
      EXPECT_GE(static_cast<int>(w.stuff), max_total) << "dlc " << dlc << " ext " << extended;
      EXPECT_LE(static_cast<int>(w.stuff) - max_total, 3) << "dlc " << dlc << " ext " << extended;
      std::printf("%s DLC %2u: worst-case bound %u stuff bits, exhaustive maximum %d\n",
                  extended ? "extended" : "standard", dlc, w.stuff, max_total);
      EXPECT_GE(static_cast<int>(w.arbitration) - (extended ? 36 : 17) - 12, max_arb);
    }
  }
  // 64 bytes: 712 bits standard, 735 extended (one less than Linux's can_frame_bits(), which also
  // counts a stuff bit after the last data bit).
  EXPECT_EQ(fd_worst_case_bits(64, false).total(), 712u);
  EXPECT_EQ(fd_worst_case_bits(64, true).total(), 735u);
}

TEST(FdReference, BusConfigRanges) {
  EXPECT_FALSE(bus_config_error(BusConfig{500'000, 2'000'000}));
  EXPECT_FALSE(bus_config_error(BusConfig{10'000, 0}));
  EXPECT_FALSE(bus_config_error(BusConfig{8'000'000, 0}));
  EXPECT_TRUE(bus_config_error(BusConfig{9'999, 0}));
  EXPECT_TRUE(bus_config_error(BusConfig{8'000'001, 0}));
  EXPECT_TRUE(bus_config_error(BusConfig{500'000, 250'000}));
  EXPECT_TRUE(bus_config_error(BusConfig{500'000, 9'000'000}));
  EXPECT_TRUE(bus_config_error(BusConfig{std::numeric_limits<double>::quiet_NaN(), 0}));
  EXPECT_TRUE(bus_config_error(BusConfig{std::numeric_limits<double>::infinity(), 0}));
}

// The polynomials against the published check values of the CRC catalogue (reveng) for the
// ASCII bytes "123456789": CRC-15/CAN 0x059E, CRC-17/CAN-FD 0x04F03, CRC-21/CAN-FD 0x0ED841.
// The catalogue entries start from 0; ISO 11898-1:2015 starts CRC-17/21 from 1 followed by zeros.
// A CRC register is linear in (start value, message), so the zero-start CRC of M is
// crc(M) XOR crc(as many zero bits as M): that cancels the ISO start value.
TEST(FdReference, CrcPolynomialsMatchPublishedCheckValues) {
  std::vector<std::uint8_t> bits, zeros;
  std::string text;
  for (char c : std::string("123456789"))
    for (int k = 7; k >= 0; --k) {
      bits.push_back(static_cast<std::uint8_t>((c >> k) & 1));
      zeros.push_back(0);
      text += ((c >> k) & 1) ? '1' : '0';
    }
  EXPECT_EQ(can_crc15(bits), 0x059Eu);
  EXPECT_EQ(can_crc17(bits) ^ can_crc17(zeros), 0x04F03u);
  EXPECT_EQ(can_crc21(bits) ^ can_crc21(zeros), 0x0ED841u);
  EXPECT_EQ(ref::long_division_crc(text, 0xC599, 15, 0), 0x059Eu);
  EXPECT_EQ(ref::long_division_crc(text, 0x3685B, 17, 0), 0x04F03u);
  EXPECT_EQ(ref::long_division_crc(text, 0x302899, 21, 0), 0x0ED841u);
  // ...and the ISO start value: the register starts at 1 0...0 in both implementations.
  EXPECT_EQ(can_crc17(bits), ref::long_division_crc(text, 0x3685B, 17, 1u << 16));
  EXPECT_EQ(can_crc21(bits), ref::long_division_crc(text, 0x302899, 21, 1u << 20));
}
