// Bit-level length and time on the bus of CAN frames (ISO 11898-1:2015), for bus-load figures
// and response-time analysis.
//
// Classic CAN: the stuffed region is SOF .. end of the CRC sequence; the CRC-15 is computed over
// SOF .. data, then stuff bits are counted exactly (a complementary bit after every 5 equal bits,
// the stuff bit itself starting the next run, including one after the last CRC bit). Fixed part
// after the CRC: CRC delimiter, ACK slot, ACK delimiter, 7 EOF = 10 bits, plus the 3-bit
// intermission (IFS), counted as bus time. Worst case (Davis et al. 2007):
//   standard: 8n + 47 + floor((34 + 8n - 1) / 4)     extended: 8n + 67 + floor((54 + 8n - 1) / 4)
// (n = data bytes; 0 for remote frames). DLC 8, standard: 135 bits; extended: 160 bits.
//
// CAN FD (FDF = 1):
//   nominal rate:  SOF, ID 11, RRS, IDE, FDF, res, BRS                   17 bits (extended: SOF,
//                  base ID 11, SRR, IDE, ID extension 18, RRS, FDF, res, BRS = 36 bits)
//   data rate (when BRS is set): ESI, DLC 4, data 8n (n = the DLC's length, 0..64),
//                  fixed stuff bit, stuff count (3-bit Gray code of the dynamic stuff bits
//                  mod 8 + even parity), fixed stuff bit, CRC-17 (n <= 16) or CRC-21 (n > 16)
//                  with a fixed stuff bit after every 4th bit, CRC delimiter
//                  = 5 + 8n + 28 (CRC-17: 4 + 17 + 6 fixed stuff bits + 1) or 5 + 8n + 33
//   nominal rate:  ACK slot, ACK delimiter, EOF 7, IFS 3                 12 bits
// Dynamic stuffing runs over SOF .. last data bit. A stuff bit that the last data bit would
// trigger is not inserted: the first fixed stuff bit (also the complement of that bit) takes its
// place (fixed stuffing has priority). Dynamic stuff bits triggered up to the bit before BRS are
// sent at the nominal rate, later ones at the data rate. The rate switches at the sample point
// of BRS and of the CRC delimiter; counting BRS at the nominal rate and the CRC delimiter at the
// data rate makes the time of the two bits together exact for any sample point.
// The CRC-17/21 (initial value 1 followed by zeros) covers SOF .. last data bit with the dynamic
// stuff bits and the stuff count, not the fixed stuff bits; it does not change the length (the
// CRC field is fixed-stuffed), so exact_frame_bits() does not compute it; encode_frame() does.
// FD worst case: floor((L - 2) / 4) dynamic stuff bits over the L = 22 + 8n (extended 41 + 8n)
// bits SOF .. data (a stuff bit after bit 5, 9, 13, ... up to the last-but-one bit), of which
// floor((17 - 2) / 4) = 3 (extended floor((36 - 2) / 4) = 8) at the nominal rate; this split
// bounds the time for any data rate >= the nominal rate.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "imptrack/timing/candump.hpp"

namespace imptrack::timing {

struct FrameBits {
  unsigned arbitration = 0;  // bits at the nominal (arbitration) rate, IFS included
  unsigned data = 0;   // CAN FD: ESI .. CRC delimiter (at the data rate if BRS is set); 0 classic
  unsigned stuff = 0;  // dynamic stuff bits included above (exact) or assumed (worst)
  [[nodiscard]] unsigned total() const { return arbitration + data; }
};

struct BusConfig {
  double bitrate = 500'000.0;  // nominal / arbitration bit rate, bit/s
  double data_bitrate = 0.0;   // CAN FD data-phase rate, bit/s; 0 = same as bitrate
  [[nodiscard]] double data_rate() const { return data_bitrate > 0.0 ? data_bitrate : bitrate; }
};

// Accepted bit rates (both phases), bit/s.
inline constexpr double kMinBitrate = 10'000.0;
inline constexpr double kMaxBitrate = 8'000'000.0;
// Why `bus` is unusable (a bit rate outside kMinBitrate..kMaxBitrate, non-finite, or a data bit
// rate below the nominal one), or nullopt if it is fine.
std::optional<std::string> bus_config_error(const BusConfig& bus);

// Unstuffed bits of a classic frame from SOF to the end of the CRC sequence (one 0/1 per entry).
std::vector<std::uint8_t> classic_stuffable_bits(const Frame& f);
// CRC-15/CAN (polynomial 0x4599, initial value 0) over bits.
std::uint16_t can_crc15(const std::vector<std::uint8_t>& bits);
// CAN FD CRC-17 (polynomial 0x1685B) and CRC-21 (0x102899), initial value 1 followed by zeros.
std::uint32_t can_crc17(const std::vector<std::uint8_t>& bits);
std::uint32_t can_crc21(const std::vector<std::uint8_t>& bits);
// The CAN FD stuff-count field for `dynamic_stuff` stuff bits: Gray code of (count mod 8) in
// bits 3..1, even parity over those three bits in bit 0 (sent MSB first).
std::uint8_t fd_stuff_count_field(unsigned dynamic_stuff);
// Stuff bits a transmitter inserts into `bits`. If `stuff_after_last` is false, a stuff bit
// triggered by the very last bit is not counted (CAN FD).
unsigned count_stuff_bits(const std::vector<std::uint8_t>& bits, bool stuff_after_last = true);

// What goes on the wire: the DLC code and the number of data bytes it carries. Classic: the
// logged DLC (len8_dlc 9..15 carry 8 bytes), remote frames no data. CAN FD: the smallest DLC
// code holding `len` bytes and that code's length (padding bytes are sent as 0).
unsigned wire_dlc(const Frame& f);
unsigned wire_data_bytes(const Frame& f);

FrameBits exact_frame_bits(const Frame& f);
FrameBits worst_frame_bits(const Frame& f);
// Worst case of a classic frame with `bytes` data bytes (formula above).
unsigned classic_worst_case_bits(unsigned bytes, bool extended);
// Worst case of a CAN FD frame carrying `bytes` data bytes (rounded up to a DLC length).
FrameBits fd_worst_case_bits(unsigned bytes, bool extended);

// The complete bit stream a transmitter sends, SOF .. end of intermission, stuff bits included
// (the ACK slot as sent, recessive). [data_begin, data_end) is the data phase of a CAN FD frame
// (ESI .. CRC delimiter; empty for classic frames).
struct WireFrame {
  std::vector<std::uint8_t> bits;
  unsigned data_begin = 0, data_end = 0;
  unsigned dynamic_stuff = 0;  // dynamic stuff bits inserted
  std::uint32_t crc = 0;       // CRC-15, -17 or -21 as sent
};
WireFrame encode_frame(const Frame& f);

// Time on the bus of a frame of `b` bits: the data phase at the data rate if the frame is CAN FD
// with BRS, everything else at the nominal rate.
inline double frame_time_s(const FrameBits& b, const Frame& f, const BusConfig& bus) {
  const double data_rate = (f.fd && (f.fd_flags & kCanFdBrs)) ? bus.data_rate() : bus.bitrate;
  return b.arbitration / bus.bitrate + b.data / data_rate;
}
inline double frame_time_us(const FrameBits& b, const Frame& f, const BusConfig& bus) {
  return 1e6 * frame_time_s(b, f, bus);
}

}  // namespace imptrack::timing
