#include "imptrack/timing/busload.hpp"

#include <array>

namespace imptrack::timing {
namespace {

// Fixed-capacity bit buffer: no allocation per frame (the longest stream, a 64-byte extended FD
// frame, has 33 + 5 + 512 bits).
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
    push_bits(v, f.id >> 18, 11);  // base ID
    v.push_back(1);                // SRR
    v.push_back(1);                // IDE
    push_bits(v, f.id & 0x3FFFF, 18);
  } else {
    push_bits(v, f.id, 11);
  }
}

unsigned data_bytes(const Frame& f) { return f.remote ? 0u : f.len; }

}  // namespace

namespace {

template <class V>
std::uint16_t crc15(const V& bits, std::size_t n) {
  std::uint16_t crc = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const bool next = ((crc >> 14) & 1u) ^ (bits[i] & 1u);
    crc = static_cast<std::uint16_t>((crc << 1) & 0x7FFF);
    if (next) crc ^= 0x4599;
  }
  return crc;
}

template <class V>
void fill_classic(V& v, const Frame& f) {
  push_header(v, f);
  v.push_back(f.remote ? 1 : 0);  // RTR
  if (f.extended) {
    v.push_back(0);  // r1
    v.push_back(0);  // r0
  } else {
    v.push_back(0);  // IDE
    v.push_back(0);  // r0
  }
  push_bits(v, f.dlc, 4);
  for (unsigned i = 0; i < data_bytes(f); ++i) push_bits(v, f.data[i], 8);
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

}  // namespace

std::vector<std::uint8_t> classic_stuffable_bits(const Frame& f) {
  std::vector<std::uint8_t> v;
  v.reserve(160);
  fill_classic(v, f);
  return v;
}

std::uint16_t can_crc15(const std::vector<std::uint8_t>& bits) { return crc15(bits, bits.size()); }

unsigned count_stuff_bits(const std::vector<std::uint8_t>& bits, bool stuff_after_last) {
  return stuff_count(bits, stuff_after_last);
}

unsigned classic_worst_case_bits(unsigned bytes, bool extended) {
  const unsigned stuffable = (extended ? 54u : 34u) + 8u * bytes;
  return stuffable + 13u + (stuffable - 1u) / 4u;  // 13 = CRC del + ACK + ACK del + EOF 7 + IFS 3
}

namespace {

// CAN FD: dynamic-stuffed region (SOF .. data) and the split point after BRS.
struct FdLayout {
  Bits bits;
  unsigned arb_len = 0;  // SOF .. BRS inclusive
};

FdLayout fd_layout(const Frame& f) {
  FdLayout l;
  push_header(l.bits, f);
  l.bits.push_back(0);  // RRS
  if (!f.extended) l.bits.push_back(0);  // IDE (extended: IDE already in the header)
  l.bits.push_back(1);  // FDF
  l.bits.push_back(0);  // res
  l.bits.push_back((f.fd_flags & kCanFdBrs) ? 1 : 0);  // BRS
  l.arb_len = static_cast<unsigned>(l.bits.size());
  l.bits.push_back((f.fd_flags & kCanFdEsi) ? 1 : 0);  // ESI
  push_bits(l.bits, f.dlc, 4);
  for (unsigned i = 0; i < f.len; ++i) push_bits(l.bits, f.data[i], 8);
  return l;
}

unsigned fd_fixed_data_tail(unsigned bytes) {
  const unsigned crc = bytes > 16 ? 21u : 17u;
  const unsigned fixed_stuff = (4u + crc + 3u) / 4u;  // 6 or 7
  return 4u + crc + fixed_stuff + 1u;                  // stuff count + CRC + FSBs + CRC delimiter
}

constexpr unsigned kFdArbTail = 12;  // ACK, ACK delimiter, EOF 7, IFS 3

}  // namespace

FrameBits exact_frame_bits(const Frame& f) {
  FrameBits r;
  if (!f.fd) {
    Bits bits;
    fill_classic(bits, f);
    r.stuff = stuff_count(bits, true);
    r.arbitration = static_cast<unsigned>(bits.size()) + r.stuff + 13u;
    return r;
  }
  FdLayout l = fd_layout(f);
  unsigned stuff_arb = 0, stuff_data = 0;
  int prev = -1, run = 0;
  for (std::size_t i = 0; i < l.bits.size(); ++i) {
    const int b = l.bits[i];
    if (b == prev) ++run;
    else {
      prev = b;
      run = 1;
    }
    if (run == 5) {
      if (i + 1 == l.bits.size()) break;
      if (i + 2 <= l.arb_len) ++stuff_arb;  // triggered up to the bit before BRS
      else ++stuff_data;
      prev = 1 - b;
      run = 1;
    }
  }
  r.stuff = stuff_arb + stuff_data;
  r.arbitration = l.arb_len + stuff_arb + kFdArbTail;
  r.data = static_cast<unsigned>(l.bits.size()) - l.arb_len + stuff_data + fd_fixed_data_tail(f.len);
  return r;
}

FrameBits worst_frame_bits(const Frame& f) {
  FrameBits r;
  if (!f.fd) {
    r.arbitration = classic_worst_case_bits(data_bytes(f), f.extended);
    r.stuff = ((f.extended ? 54u : 34u) + 8u * data_bytes(f) - 1u) / 4u;
    return r;
  }
  const unsigned arb_len = f.extended ? 33u : 17u;
  const unsigned dyn_len = arb_len + 5u + 8u * f.len;
  const unsigned total_stuff = (dyn_len - 2u) / 4u;  // triggers at bit 4, 8, ... up to the penultimate bit
  const unsigned stuff_arb = (arb_len - 2u) / 4u;
  r.stuff = total_stuff;
  r.arbitration = arb_len + stuff_arb + kFdArbTail;
  r.data = dyn_len - arb_len + (total_stuff - stuff_arb) + fd_fixed_data_tail(f.len);
  return r;
}

}  // namespace imptrack::timing
