// Bit-level length of CAN frames for bus-load figures.
//
// Classic CAN (ISO 11898-1): the stuffed region is SOF .. end of the CRC sequence; the CRC-15 is
// computed over SOF .. data, then stuff bits are counted exactly (a complementary bit after every
// 5 equal bits, the stuff bit itself starting the next run, including one after the last CRC
// bit). Fixed part after the CRC: CRC delimiter, ACK slot, ACK delimiter, 7 EOF = 10 bits, plus
// the 3-bit intermission (IFS) which is counted as bus time. Worst case (Davis et al. 2007):
//   standard: 8n + 47 + floor((34 + 8n - 1) / 4)     extended: 8n + 67 + floor((54 + 8n - 1) / 4)
// (n = data bytes; 0 for remote frames). DLC 8, standard: 135 bits; extended: 160 bits.
//
// CAN FD (ISO 11898-1:2015): arbitration phase (nominal rate) = SOF .. BRS, then after the CRC
// delimiter ACK, ACK delimiter, 7 EOF and 3 IFS (12 bits); data phase (data rate if BRS is set)
// = ESI, DLC, data, the fixed-stuffed stuff-count field (3-bit Gray count + parity) and CRC-17
// (<= 16 bytes) or CRC-21 (> 16 bytes), one fixed stuff bit before the stuff count and one after
// every 4 bits (6 for CRC-17, 7 for CRC-21), and the CRC delimiter. Dynamic stuffing runs over
// SOF .. last data bit; a stuff bit triggered by the last data bit is not inserted (the fixed
// stuff bit that follows takes its place). Stuff bits triggered up to the bit before BRS belong
// to the arbitration phase, later ones to the data phase.
#pragma once

#include <cstdint>
#include <vector>

#include "imptrack/timing/candump.hpp"

namespace imptrack::timing {

struct FrameBits {
  unsigned arbitration = 0;  // bits at the nominal (arbitration) rate, IFS included
  unsigned data = 0;         // bits at the data rate (CAN FD with BRS; 0 for classic frames)
  unsigned stuff = 0;        // dynamic stuff bits included above (exact) or assumed (worst)
  [[nodiscard]] unsigned total() const { return arbitration + data; }
};

struct BusConfig {
  double bitrate = 500'000.0;      // nominal / arbitration bit rate, bit/s
  double data_bitrate = 0.0;       // CAN FD data-phase rate, bit/s; 0 = same as bitrate
  [[nodiscard]] double data_rate() const { return data_bitrate > 0.0 ? data_bitrate : bitrate; }
};

// Unstuffed bits of a classic frame from SOF to the end of the CRC sequence (one 0/1 per entry).
std::vector<std::uint8_t> classic_stuffable_bits(const Frame& f);
// CRC-15/CAN (polynomial 0x4599, initial value 0) over bits.
std::uint16_t can_crc15(const std::vector<std::uint8_t>& bits);
// Stuff bits a transmitter inserts into `bits`. If `stuff_after_last` is false, a stuff bit
// triggered by the very last bit is not counted (CAN FD).
unsigned count_stuff_bits(const std::vector<std::uint8_t>& bits, bool stuff_after_last = true);

FrameBits exact_frame_bits(const Frame& f);
FrameBits worst_frame_bits(const Frame& f);
// Worst case of a classic frame with `bytes` data bytes (formula above).
unsigned classic_worst_case_bits(unsigned bytes, bool extended);

inline double frame_time_s(const FrameBits& b, const Frame& f, const BusConfig& bus) {
  const double data_rate = (f.fd && (f.fd_flags & kCanFdBrs)) ? bus.data_rate() : bus.bitrate;
  return b.arbitration / bus.bitrate + b.data / data_rate;
}

}  // namespace imptrack::timing
