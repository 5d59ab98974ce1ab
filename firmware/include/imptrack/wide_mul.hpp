// Exact signed 32 x 32 -> 64 bit product.
//
// Why: ARMv6-M (Cortex-M0/M0+) has no 32x32->64 multiply (no SMULL); GCC turns
// `std::int64_t{a} * std::int64_t{b}` into a call to libgcc's 64x64 `__muldi3` (~40-60
// instructions). Four 16x16 partial products, each one 32-bit MULS, give the same product
// exactly in about 20 instructions. Where the core has a widening multiply (x86-64, ARMv7-M
// SMULL) the plain int64 product is one instruction, so wide_mul() uses the partial products
// only on ARMv6-M; both give the identical value for every input (tests/unit, exhaustive edge
// cases and 10^6 random pairs), which keeps the PIL bit-identical to the host build.
//
// Derivation (no overflow, no UB): a = ah * 2^16 + al with ah = a >> 16 (arithmetic shift,
// defined in C++20) in [-2^15, 2^15) and al = a & 0xFFFF in [0, 2^16); same for b. Then
//   a * b = ah*bh * 2^32 + (ah*bl + al*bh) * 2^16 + al*bl
// with |ah*bh| <= 2^30, ah*bl and al*bh in (-2^31, 2^31) (int32), al*bl < 2^32 (uint32). The
// recombination is done in uint64 (modular, no signed overflow, no left shift of a negative
// value); the exact product has |a*b| <= 2^62, so converting the result back is exact.
//
// Freestanding: only <cstdint>; constexpr.
#pragma once

#include <cstdint>

namespace imptrack {

namespace wide_mul_detail {

constexpr std::int64_t mul_partial(std::int32_t a, std::int32_t b) noexcept {
  const std::int32_t ah = a >> 16;
  const std::int32_t bh = b >> 16;
  const std::uint32_t al = static_cast<std::uint32_t>(a) & 0xFFFFu;
  const std::uint32_t bl = static_cast<std::uint32_t>(b) & 0xFFFFu;
  const std::int32_t hh = ah * bh;                             // |.| <= 2^30
  const std::int32_t hl = ah * static_cast<std::int32_t>(bl);  // (-2^31, 2^31)
  const std::int32_t lh = static_cast<std::int32_t>(al) * bh;  // (-2^31, 2^31)
  const std::uint32_t ll = al * bl;                            // < 2^32
  // hh * 2^32 + ll is hh's bits over ll's (ll < 2^32): no add. The rest is modulo 2^64
  // (unsigned, defined); the true product is within int64, so the conversion back is exact.
  const std::uint64_t base = (std::uint64_t{static_cast<std::uint32_t>(hh)} << 32) | ll;
  const std::int64_t mid = std::int64_t{hl} + std::int64_t{lh};  // |.| < 2^32
  return static_cast<std::int64_t>(base + (static_cast<std::uint64_t>(mid) << 16));
}

}  // namespace wide_mul_detail

// The exact product a * b as int64, by the fastest exact means on this core.
constexpr std::int64_t wide_mul(std::int32_t a, std::int32_t b) noexcept {
#if defined(__ARM_ARCH_6M__)
  return wide_mul_detail::mul_partial(a, b);
#else
  return std::int64_t{a} * std::int64_t{b};
#endif
}

}  // namespace imptrack
