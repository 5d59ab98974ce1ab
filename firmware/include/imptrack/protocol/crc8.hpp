// CRC-8 SAE J1850: polynomial 0x1D, initial value 0xFF, final XOR 0xFF, no reflection.
// Check value: crc8_j1850("123456789") == 0x4B. Table-driven: a 256-byte table computed at
// compile time (flash, not RAM). The bitwise loop cost ~690 instructions per frame on
// Cortex-M (three frames per cycle: ~2070 of a 2801-instruction cycle), the table one load and
// one xor per byte.
#pragma once

#include <cstddef>
#include <cstdint>

namespace imptrack::protocol {

// Continues a CRC over `len` bytes. Start with kCrc8Init; finish with crc8_finish.
inline constexpr std::uint8_t kCrc8Init = 0xFF;

namespace crc8_detail {

struct Table {
  std::uint8_t v[256];
};

constexpr Table make_table() noexcept {
  Table t{};
  for (unsigned i = 0; i < 256; ++i) {
    auto crc = static_cast<std::uint8_t>(i);
    for (int b = 0; b < 8; ++b) {
      crc = (crc & 0x80u) ? static_cast<std::uint8_t>((static_cast<unsigned>(crc) << 1) ^ 0x1Du)
                          : static_cast<std::uint8_t>(static_cast<unsigned>(crc) << 1);
    }
    t.v[i] = crc;
  }
  return t;
}

inline constexpr Table kTable = make_table();

}  // namespace crc8_detail

constexpr std::uint8_t crc8_update(std::uint8_t crc, const std::uint8_t* data,
                                   std::size_t len) noexcept {
  for (std::size_t i = 0; i < len; ++i) {
    crc = crc8_detail::kTable.v[static_cast<std::uint8_t>(crc ^ data[i])];
  }
  return crc;
}

constexpr std::uint8_t crc8_finish(std::uint8_t crc) noexcept {
  return static_cast<std::uint8_t>(crc ^ 0xFFu);
}

constexpr std::uint8_t crc8_j1850(const std::uint8_t* data, std::size_t len) noexcept {
  return crc8_finish(crc8_update(kCrc8Init, data, len));
}

}  // namespace imptrack::protocol
