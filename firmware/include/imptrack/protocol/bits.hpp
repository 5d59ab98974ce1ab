// Intel (little-endian) signal packing in an 8-byte CAN payload, with DBC bit numbering
// (bit 0 = LSB of byte 0). Signed signals are two's complement of `len` bits. No UB: shifts
// are on unsigned 64-bit values only.
#pragma once

#include <cstdint>

namespace imptrack::protocol {

constexpr std::uint64_t load_le64(const std::uint8_t (&d)[8]) noexcept {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | d[i];
  return v;
}

constexpr void store_le64(std::uint64_t v, std::uint8_t (&d)[8]) noexcept {
  for (int i = 0; i < 8; ++i) {
    d[i] = static_cast<std::uint8_t>(v & 0xFFu);
    v >>= 8;
  }
}

constexpr std::uint64_t bit_mask(unsigned len) noexcept {
  return len >= 64 ? ~std::uint64_t{0} : ((std::uint64_t{1} << len) - 1u);
}

constexpr std::uint64_t get_unsigned(std::uint64_t word, unsigned start, unsigned len) noexcept {
  return (word >> start) & bit_mask(len);
}

constexpr std::int64_t get_signed(std::uint64_t word, unsigned start, unsigned len) noexcept {
  const std::uint64_t raw = get_unsigned(word, start, len);
  const std::uint64_t sign = std::uint64_t{1} << (len - 1u);
  // (raw ^ sign) - sign sign-extends without shifting a negative value.
  return static_cast<std::int64_t>(raw ^ sign) - static_cast<std::int64_t>(sign);
}

constexpr std::uint64_t put_unsigned(std::uint64_t word, unsigned start, unsigned len,
                                     std::uint64_t value) noexcept {
  const std::uint64_t m = bit_mask(len) << start;
  return (word & ~m) | ((value << start) & m);
}

constexpr std::uint64_t put_signed(std::uint64_t word, unsigned start, unsigned len,
                                   std::int64_t value) noexcept {
  return put_unsigned(word, start, len, static_cast<std::uint64_t>(value) & bit_mask(len));
}

// Range of a signed field of `len` bits.
constexpr std::int64_t signed_max(unsigned len) noexcept {
  return static_cast<std::int64_t>(bit_mask(len - 1u));
}
constexpr std::int64_t signed_min(unsigned len) noexcept { return -signed_max(len) - 1; }

constexpr std::int64_t clamp_signed(std::int64_t v, unsigned len) noexcept {
  if (v > signed_max(len)) return signed_max(len);
  if (v < signed_min(len)) return signed_min(len);
  return v;
}

}  // namespace imptrack::protocol
