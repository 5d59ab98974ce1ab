// An independent bit-level CAN / CAN FD transmitter model (ISO 11898-1:2015), written for the
// tests from the standard's frame layout, without sharing code or formulation with
// tools/timing/src/busload.cpp:
//   - frames are built as strings of '0'/'1', field by field, from a plain description;
//   - stuffing is stated on the output: after a frame bit is sent, if the last five bits on the
//     wire (stuff bits included) are equal, their complement is sent;
//   - CRCs are remainders of polynomial long division of the message, augmented by n zeros, with
//     the initial value XORed into its first n bits (the closed form of a shift register that
//     starts from that value);
//   - the stuff count's Gray code and parity come from a table.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace imptrack::timing::reference {

struct RefFrame {
  bool fd = false;
  bool extended = false;
  bool remote = false;  // classic only
  bool brs = false, esi = false;
  std::uint32_t id = 0;
  unsigned dlc = 0;                // the DLC code sent (classic 0..15, FD 0..15)
  std::vector<std::uint8_t> data;  // the bytes sent (classic min(dlc, 8), FD the DLC's length)
};

struct RefResult {
  std::string wire;           // every bit sent, SOF .. intermission
  unsigned nominal_bits = 0;  // bits at the nominal rate
  unsigned data_bits = 0;     // FD: ESI .. CRC delimiter
  unsigned dynamic_stuff = 0;
  std::uint32_t crc = 0;
};

inline unsigned fd_bytes_for_dlc(unsigned dlc) {
  static const unsigned table[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
  return table[dlc & 15];
}

inline std::string bin(std::uint64_t v, int width) {
  std::string s;
  for (int i = width - 1; i >= 0; --i) s += ((v >> i) & 1) ? '1' : '0';
  return s;
}

// Remainder of (message * x^n + init * x^len(message)) / poly; `poly` given with its x^n term.
inline std::uint32_t long_division_crc(const std::string& message, std::uint64_t poly, int n,
                                       std::uint64_t init) {
  std::string a = message + std::string(static_cast<std::size_t>(n), '0');
  const std::string p = bin(poly, n + 1);
  const std::string i = bin(init, n);
  for (int k = 0; k < n && k < static_cast<int>(a.size()); ++k)
    if (i[static_cast<std::size_t>(k)] == '1')
      a[static_cast<std::size_t>(k)] = a[static_cast<std::size_t>(k)] == '1' ? '0' : '1';
  std::vector<std::size_t> terms;  // the polynomial's non-zero coefficients, highest first
  for (int j = 0; j <= n; ++j)
    if (p[static_cast<std::size_t>(j)] == '1') terms.push_back(static_cast<std::size_t>(j));
  for (std::size_t k = 0; k + static_cast<std::size_t>(n) < a.size(); ++k) {
    if (a[k] != '1') continue;
    for (std::size_t j : terms) a[k + j] ^= 1;  // '0' <-> '1' (0x30 <-> 0x31)
  }
  std::uint32_t r = 0;
  for (std::size_t k = a.size() - static_cast<std::size_t>(n); k < a.size(); ++k)
    r = (r << 1) | (a[k] == '1' ? 1u : 0u);
  return r;
}

// Sends `bits` onto `wire` with dynamic stuffing. `count` is incremented per stuff bit sent;
// if `suppress_after_last`, the stuff bit due after the last bit of `bits` is not sent.
// `*wire_after_mark` receives the wire length right after bit `mark` of `bits` was sent.
inline void send_stuffed(std::string& wire, const std::string& bits, unsigned& count,
                         bool suppress_after_last, std::size_t* wire_after_mark = nullptr,
                         std::size_t mark = 0) {
  for (std::size_t k = 0; k < bits.size(); ++k) {
    wire += bits[k];
    if (k == mark && wire_after_mark) *wire_after_mark = wire.size();
    const bool last = k + 1 == bits.size();
    if (wire.size() >= 5 && (wire.compare(wire.size() - 5, 5, "00000") == 0 ||
                             wire.compare(wire.size() - 5, 5, "11111") == 0)) {
      if (last && suppress_after_last) break;
      wire += wire.back() == '0' ? '1' : '0';
      ++count;
    }
  }
}

inline RefResult encode(const RefFrame& f) {
  RefResult r;
  r.wire.reserve(800);
  std::string head = "0";  // SOF
  if (f.extended) {
    head += bin(f.id >> 18, 11);
    head += "1";  // SRR
    head += "1";  // IDE
    head += bin(f.id & 0x3FFFF, 18);
  } else {
    head += bin(f.id, 11);
  }
  std::string payload;
  for (auto b : f.data) payload += bin(b, 8);

  if (!f.fd) {
    std::string msg = head;
    msg += f.remote ? "1" : "0";  // RTR
    msg += "00";                  // extended: r1 (FDF) r0; standard: IDE r0
    msg += bin(f.dlc, 4);
    msg += payload;
    r.crc =
        long_division_crc(msg, 0xC599, 15, 0);  // x^15 + x^14 + x^10 + x^8 + x^7 + x^4 + x^3 + 1
    msg += bin(r.crc, 15);
    send_stuffed(r.wire, msg, r.dynamic_stuff, false);
    r.wire += "1";        // CRC delimiter
    r.wire += "11";       // ACK slot (as sent), ACK delimiter
    r.wire += "1111111";  // EOF
    r.wire += "111";      // intermission
    r.nominal_bits = static_cast<unsigned>(r.wire.size());
    return r;
  }

  std::string arb = head;
  arb += "0";                   // RRS
  if (!f.extended) arb += "0";  // IDE
  arb += "1";                   // FDF
  arb += "0";                   // res
  arb += f.brs ? "1" : "0";     // BRS
  std::string ctrl = f.esi ? "1" : "0";
  ctrl += bin(f.dlc, 4);
  const std::string dyn = arb + ctrl + payload;
  // The rate switches after BRS: everything sent after it (a stuff bit BRS triggers included)
  // up to the CRC delimiter is the data phase.
  std::size_t data_begin = 0;
  send_stuffed(r.wire, dyn, r.dynamic_stuff, true, &data_begin, arb.size() - 1);
  static const char* gray_parity[8] = {"0000", "0011", "0110", "0101",
                                       "1100", "1111", "1010", "1001"};
  const std::string sc = gray_parity[r.dynamic_stuff % 8];
  const bool crc21 = fd_bytes_for_dlc(f.dlc) > 16;
  // CRC-17: x^17+x^16+x^14+x^13+x^11+x^6+x^4+x^3+x+1; CRC-21: x^21+x^20+x^13+x^11+x^7+x^4+x^3+1.
  const std::string crc_input = r.wire + sc;
  r.crc = crc21 ? long_division_crc(crc_input, 0x302899, 21, 1u << 20)
                : long_division_crc(crc_input, 0x3685B, 17, 1u << 16);
  const std::string field = sc + bin(r.crc, crc21 ? 21 : 17);
  for (std::size_t k = 0; k < field.size(); ++k) {
    if (k % 4 == 0) r.wire += r.wire.back() == '0' ? '1' : '0';  // fixed stuff bit
    r.wire += field[k];
  }
  r.wire += "1";  // CRC delimiter
  r.data_bits = static_cast<unsigned>(r.wire.size() - data_begin);
  r.wire +=
      "11"
      "1111111"
      "111";  // ACK slot, ACK delimiter, EOF, intermission
  r.nominal_bits = static_cast<unsigned>(r.wire.size()) - r.data_bits;
  return r;
}

}  // namespace imptrack::timing::reference
