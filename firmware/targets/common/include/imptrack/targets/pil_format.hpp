// File format of the processor-in-the-loop (PIL) run, shared by the MCU image and the host tool.
// Little-endian 32-bit words on both sides (x86-64 and Arm), written and read with memcpy.
//
//   input  file: PilHeader, then `steps` InputRecord<N>  (4 (N + 4) + 16 bytes each)
//   output file: PilHeader (copied from the input), then `steps` OutputRecord (24 bytes each)
//
// Signal words hold the IEEE-754 single-precision bits (float builds) or the int32 raw value of
// Fixed<QV> in the build's scaled units (fixed-point builds).
#pragma once

#include <cstddef>
#include <cstdint>

namespace imptrack::pil {

inline constexpr std::uint32_t kMagic = 0x4C495049u;  // "IPIL"
inline constexpr std::uint32_t kVersion = 2;

// kFixed: Fixed<QV> x Fixed<QC> (exact policy); kFixedShort: Fixed<QV> x ShortCoef (coef_frac 0).
enum class Scalar : std::uint32_t { kFloat = 1, kFixed = 2, kFixedShort = 3 };

struct PilHeader {
  std::uint32_t magic;
  std::uint32_t version;
  std::uint32_t scalar;  // Scalar
  std::uint32_t n;       // plant order
  std::uint32_t r;       // reference-model order
  std::uint32_t steps;
  std::uint32_t value_frac;  // QV (fixed) or 0
  std::uint32_t coef_frac;   // QC (fixed) or 0
};
static_assert(sizeof(PilHeader) == 32);

// Supervisor actions applied before the step of the same record.
inline constexpr std::uint32_t kFlagEnable = 1u << 0;   // enable(x, u_applied)
inline constexpr std::uint32_t kFlagDisable = 1u << 1;  // disable()
inline constexpr std::uint32_t kFlagReset = 1u << 2;    // reset()

template <std::size_t N>
struct InputRecord {
  std::uint32_t flags;
  std::uint32_t x[N];
  std::uint32_t y;
  std::uint32_t y_r;
  std::uint32_t u_applied;
  // The same cycle as CAN frames (bus path, see record_port.hpp): REFERENCE(k) and SENSOR(k) as
  // the plant sends them (CRC-8 and alive counter included).
  std::uint8_t reference_frame[8];
  std::uint8_t sensor_frame[8];
};

inline constexpr std::uint32_t kOutSaturated = 1u << 0;
inline constexpr std::uint32_t kOutHeld = 1u << 1;
inline constexpr std::uint32_t kOutEnabled = 1u << 2;

struct OutputRecord {
  std::uint32_t u;
  std::uint32_t v;
  std::uint32_t status;  // kOut* bits
  std::uint32_t xc0;     // internal-model state x_c[0] after the step (catches state drift early)
  std::uint8_t command_frame[8];  // bus path: the encoded COMMAND(k) frame
};
static_assert(sizeof(OutputRecord) == 24);

}  // namespace imptrack::pil
