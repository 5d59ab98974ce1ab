#include "imptrack/timing/busload.hpp"

#include <array>
#include <cmath>

#include <fmt/format.h>

namespace imptrack::timing {
namespace {

// Fixed-capacity bit buffer: no allocation per frame (the longest stream, a 64-byte extended FD
// frame, has 41 + 512 bits before the CRC field).
struct Bits {
  std::array<std::uint8_t, 640> b{};
  std::size_t n = 0;
  void push_back(std::uint8_t v) { b[n++] = v; }
  [[nodiscard]] std::size_t size() const { return n; }
  std::uint8_t operator[](std::size_t i) const { return b[i]; }
};

template <class V>
void push_bits(V& v, std::uint32_t value, int n) {
  for (int i = n - 1; i >= 0; --i) v.push_back(static_cast<std::uint8_t>((value >> i) & 1u));
}

// SOF + identifier part of both classic and FD frames (up to, not including, RTR/RRS).
template <class V>
void push_header(V& v, const Frame& f) {
  v.push_back(0);  // SOF
  if (f.extended) {
    push_bits(v, (f.id >> 18) & 0x7FF, 11);  // base ID
    v.push_back(1);                          // SRR
    v.push_back(1);                          // IDE
    push_bits(v, f.id & 0x3FFFF, 18);
  } else {
    push_bits(v, f.id & 0x7FF, 11);
  }
}

std::uint8_t data_byte(const Frame& f, unsigned i) {
  return i < f.len ? f.data[i] : std::uint8_t{0};
}

template <class V>
std::uint32_t crc_bits(const V& bits, std::size_t n, unsigned width, std::uint32_t poly,
                       std::uint32_t init) {
  const std::uint32_t top = 1u << (width - 1), mask = (top << 1) - 1u;
  std::uint32_t crc = init;
  for (std::size_t i = 0; i < n; ++i) {
    const bool next = ((crc & top) != 0) != ((bits[i] & 1u) != 0);
    crc = (crc << 1) & mask;
    if (next) crc ^= poly;
  }
  return crc;
}

template <class V>
std::uint16_t crc15(const V& bits, std::size_t n) {
  return static_cast<std::uint16_t>(crc_bits(bits, n, 15, 0x4599, 0));
}

template <class V>
void fill_classic(V& v, const Frame& f) {
  push_header(v, f);
  v.push_back(f.remote ? 1 : 0);  // RTR
  v.push_back(0);                 // standard: IDE; extended: r1 (FDF)
  v.push_back(0);                 // r0
  push_bits(v, wire_dlc(f), 4);
  const unsigned n = wire_data_bytes(f);
  for (unsigned i = 0; i < n; ++i) push_bits(v, data_byte(f, i), 8);
  push_bits(v, crc15(v, v.size()), 15);
}

template <class V>
unsigned stuff_count(const V& bits, bool stuff_after_last) {
  unsigned stuff = 0;
  int prev = -1;
  int run = 0;
  const std::size_t n = bits.size();
  for (std::size_t i = 0; i < n; ++i) {
    const int b = bits[i];
    if (b == prev) {
      ++run;
    } else {
      prev = b;
      run = 1;
    }
    if (run == 5) {
      if (i + 1 == n && !stuff_after_last) break;
      ++stuff;
      prev = 1 - b;  // the stuff bit starts the next run
      run = 1;
    }
  }
  return stuff;
}

// CAN FD: dynamic-stuffed region (SOF .. data) and the split point after BRS.
struct FdLayout {
  Bits bits;
  unsigned arb_len = 0;  // SOF .. BRS inclusive
};

FdLayout fd_layout(const Frame& f) {
  FdLayout l;
  push_header(l.bits, f);
  l.bits.push_back(0);                                 // RRS
  if (!f.extended) l.bits.push_back(0);                // IDE (extended: IDE already in the header)
  l.bits.push_back(1);                                 // FDF
  l.bits.push_back(0);                                 // res
  l.bits.push_back((f.fd_flags & kCanFdBrs) ? 1 : 0);  // BRS
  l.arb_len = static_cast<unsigned>(l.bits.size());
  l.bits.push_back((f.fd_flags & kCanFdEsi) ? 1 : 0);  // ESI
  push_bits(l.bits, wire_dlc(f), 4);
  const unsigned n = wire_data_bytes(f);
  for (unsigned i = 0; i < n; ++i) push_bits(l.bits, data_byte(f, i), 8);
  return l;
}

unsigned fd_crc_width(unsigned bytes) { return bytes > 16 ? 21u : 17u; }

unsigned fd_fixed_data_tail(unsigned bytes) {
  const unsigned crc = fd_crc_width(bytes);
  const unsigned fixed_stuff = (4u + crc + 3u) / 4u;  // 6 or 7
  return 4u + crc + fixed_stuff + 1u;                 // stuff count + CRC + FSBs + CRC delimiter
}

constexpr unsigned kFdArbHeader = 17, kFdArbHeaderExt = 36;  // SOF .. BRS
constexpr unsigned kFdArbTail = 12;                          // ACK, ACK delimiter, EOF 7, IFS 3
constexpr unsigned kClassicTail = 13;                        // CRC del, ACK, ACK del, EOF 7, IFS 3

}  // namespace

std::optional<std::string> bus_config_error(const BusConfig& bus) {
  auto bad = [](double r) { return !std::isfinite(r) || r < kMinBitrate || r > kMaxBitrate; };
  if (bad(bus.bitrate))
    return fmt::format("bit rate {} bit/s is outside {:.0f}..{:.0f} bit/s", bus.bitrate,
                       kMinBitrate, kMaxBitrate);
  if (bus.data_bitrate != 0.0) {
    if (bad(bus.data_bitrate))
      return fmt::format("data bit rate {} bit/s is outside {:.0f}..{:.0f} bit/s", bus.data_bitrate,
                         kMinBitrate, kMaxBitrate);
    if (bus.data_bitrate < bus.bitrate)
      return fmt::format("data bit rate {} bit/s is below the nominal bit rate {} bit/s",
                         bus.data_bitrate, bus.bitrate);
  }
  return std::nullopt;
}

unsigned wire_dlc(const Frame& f) {
  if (f.fd) return fd_len_to_dlc(f.len > 64 ? std::uint8_t{64} : f.len);
  if (f.remote) return f.dlc <= 15 ? f.dlc : f.len & 0x0Fu;
  if (f.dlc == f.len || (f.len == 8 && f.dlc > 8 && f.dlc <= 15)) return f.dlc;
  return f.len > 8 ? 8u : f.len;  // a frame built without its DLC code
}

unsigned wire_data_bytes(const Frame& f) {
  if (f.fd) return fd_dlc_to_len(static_cast<std::uint8_t>(wire_dlc(f)));
  if (f.remote) return 0;
  return f.len > 8 ? 8u : f.len;
}

std::vector<std::uint8_t> classic_stuffable_bits(const Frame& f) {
  std::vector<std::uint8_t> v;
  v.reserve(160);
  fill_classic(v, f);
  return v;
}

std::uint16_t can_crc15(const std::vector<std::uint8_t>& bits) { return crc15(bits, bits.size()); }
std::uint32_t can_crc17(const std::vector<std::uint8_t>& bits) {
  return crc_bits(bits, bits.size(), 17, 0x1685B, 1u << 16);
}
std::uint32_t can_crc21(const std::vector<std::uint8_t>& bits) {
  return crc_bits(bits, bits.size(), 21, 0x102899, 1u << 20);
}

std::uint8_t fd_stuff_count_field(unsigned dynamic_stuff) {
  const unsigned c = dynamic_stuff % 8u;
  const unsigned gray = c ^ (c >> 1);
  const unsigned parity = (gray ^ (gray >> 1) ^ (gray >> 2)) & 1u;
  return static_cast<std::uint8_t>((gray << 1) | parity);
}

unsigned count_stuff_bits(const std::vector<std::uint8_t>& bits, bool stuff_after_last) {
  return stuff_count(bits, stuff_after_last);
}

unsigned classic_worst_case_bits(unsigned bytes, bool extended) {
  const unsigned stuffable = (extended ? 54u : 34u) + 8u * bytes;
  return stuffable + kClassicTail + (stuffable - 1u) / 4u;
}

FrameBits fd_worst_case_bits(unsigned bytes, bool extended) {
  const unsigned n = fd_dlc_to_len(
      fd_len_to_dlc(bytes > 64 ? std::uint8_t{64} : static_cast<std::uint8_t>(bytes)));
  const unsigned arb_len = extended ? kFdArbHeaderExt : kFdArbHeader;
  const unsigned dyn_len = arb_len + 5u + 8u * n;
  const unsigned total_stuff =
      (dyn_len - 2u) / 4u;  // triggers at bit 5, 9, ... up to the last-but-one bit
  const unsigned stuff_arb = (arb_len - 2u) / 4u;  // triggers up to the bit before BRS
  FrameBits r;
  r.stuff = total_stuff;
  r.arbitration = arb_len + stuff_arb + kFdArbTail;
  r.data = dyn_len - arb_len + (total_stuff - stuff_arb) + fd_fixed_data_tail(n);
  return r;
}

FrameBits exact_frame_bits(const Frame& f) {
  FrameBits r;
  if (!f.fd) {
    Bits bits;
    fill_classic(bits, f);
    r.stuff = stuff_count(bits, true);
    r.arbitration = static_cast<unsigned>(bits.size()) + r.stuff + kClassicTail;
    return r;
  }
  FdLayout l = fd_layout(f);
  unsigned stuff_arb = 0, stuff_data = 0;
  int prev = -1, run = 0;
  for (std::size_t i = 0; i < l.bits.size(); ++i) {
    const int b = l.bits[i];
    if (b == prev) {
      ++run;
    } else {
      prev = b;
      run = 1;
    }
    if (run == 5) {
      if (i + 1 == l.bits.size()) break;    // the fixed stuff bit takes its place
      if (i + 2 <= l.arb_len) ++stuff_arb;  // triggered up to the bit before BRS
      else ++stuff_data;
      prev = 1 - b;
      run = 1;
    }
  }
  r.stuff = stuff_arb + stuff_data;
  r.arbitration = l.arb_len + stuff_arb + kFdArbTail;
  r.data = static_cast<unsigned>(l.bits.size()) - l.arb_len + stuff_data +
           fd_fixed_data_tail(wire_data_bytes(f));
  return r;
}

FrameBits worst_frame_bits(const Frame& f) {
  if (f.fd) return fd_worst_case_bits(wire_data_bytes(f), f.extended);
  FrameBits r;
  const unsigned n = wire_data_bytes(f);
  r.arbitration = classic_worst_case_bits(n, f.extended);
  r.stuff = ((f.extended ? 54u : 34u) + 8u * n - 1u) / 4u;
  return r;
}

WireFrame encode_frame(const Frame& f) {
  WireFrame w;
  auto& out = w.bits;
  out.reserve(800);
  // Dynamic stuffing of `src` into `out`; `last_may_stuff` false: no stuff bit after the last bit.
  auto stuff_into = [&](const auto& src, std::size_t n, bool last_may_stuff, std::size_t split,
                        unsigned* before_split) {
    int prev = -1, run = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const int b = src[i];
      out.push_back(static_cast<std::uint8_t>(b));
      if (b == prev) {
        ++run;
      } else {
        prev = b;
        run = 1;
      }
      if (run == 5 && (i + 1 < n || last_may_stuff)) {
        out.push_back(static_cast<std::uint8_t>(1 - b));
        ++w.dynamic_stuff;
        if (before_split && i + 1 < split) ++*before_split;
        prev = 1 - b;
        run = 1;
      }
    }
  };
  if (!f.fd) {
    Bits bits;
    fill_classic(bits, f);
    w.crc = crc15(bits, bits.size() - 15);
    stuff_into(bits, bits.size(), true, 0, nullptr);
    out.push_back(1);  // CRC delimiter
    w.data_begin = w.data_end = static_cast<unsigned>(out.size());
  } else {
    FdLayout l = fd_layout(f);
    unsigned arb_stuff = 0;
    stuff_into(l.bits, l.bits.size(), false, l.arb_len, &arb_stuff);
    w.data_begin = l.arb_len + arb_stuff;
    const std::uint8_t sc = fd_stuff_count_field(w.dynamic_stuff);
    // CRC over the stuffed dynamic region and the stuff count (no fixed stuff bits).
    std::vector<std::uint8_t> crc_in(out.begin(), out.end());
    push_bits(crc_in, sc, 4);
    const unsigned bytes = wire_data_bytes(f);
    const unsigned width = fd_crc_width(bytes);
    w.crc = width == 17 ? can_crc17(crc_in) : can_crc21(crc_in);
    std::vector<std::uint8_t> field;  // stuff count + CRC, fixed-stuffed below
    push_bits(field, sc, 4);
    push_bits(field, w.crc, static_cast<int>(width));
    for (std::size_t i = 0; i < field.size(); ++i) {
      if (i % 4 == 0) out.push_back(static_cast<std::uint8_t>(1 - out.back()));  // fixed stuff bit
      out.push_back(field[i]);
    }
    out.push_back(1);  // CRC delimiter
    w.data_end = static_cast<unsigned>(out.size());
  }
  out.push_back(1);                                  // ACK slot as sent
  out.push_back(1);                                  // ACK delimiter
  for (int i = 0; i < 7 + 3; ++i) out.push_back(1);  // EOF, intermission
  return w;
}

}  // namespace imptrack::timing
