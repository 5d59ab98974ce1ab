// CRC-8 SAE J1850: polynomial 0x1D, initial value 0xFF, final XOR 0xFF, no reflection.
// Check value: crc8_j1850("123456789") == 0x4B. Table-free (bitwise) to keep flash small; the
// whole frame is 9 bytes, so the cost is ~72 shift/xor steps.
#pragma once

#include <cstddef>
#include <cstdint>

namespace imptrack::protocol {

// Continues a CRC over `len` bytes. Start with kCrc8Init; finish with crc8_finish.
inline constexpr std::uint8_t kCrc8Init = 0xFF;

constexpr std::uint8_t crc8_update(std::uint8_t crc, const std::uint8_t* data,
                                   std::size_t len) noexcept {
  for (std::size_t i = 0; i < len; ++i) {
    crc = static_cast<std::uint8_t>(crc ^ data[i]);
    for (int b = 0; b < 8; ++b) {
      crc = (crc & 0x80u) ? static_cast<std::uint8_t>((crc << 1) ^ 0x1Du)
                          : static_cast<std::uint8_t>(crc << 1);
    }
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
