// candump log parsing: one line in, one frame (or a reason) out. Pure function over a
// string_view: it never reads outside the view it is given and never throws.
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

namespace imptrack::timing {

inline constexpr std::uint32_t kCanEffFlag = 0x80000000u;  // CAN_EFF_FLAG (linux/can.h)
inline constexpr std::uint32_t kCanRtrFlag = 0x40000000u;  // CAN_RTR_FLAG
inline constexpr std::uint32_t kCanErrFlag = 0x20000000u;  // CAN_ERR_FLAG
inline constexpr std::uint32_t kCanSffMask = 0x000007FFu;
inline constexpr std::uint32_t kCanEffMask = 0x1FFFFFFFu;

inline constexpr std::uint8_t kCanFdBrs = 0x01;  // CANFD_BRS
inline constexpr std::uint8_t kCanFdEsi = 0x02;  // CANFD_ESI
inline constexpr std::uint8_t kCanFdFdf = 0x04;  // CANFD_FDF

struct Frame {
  std::int64_t timestamp_ns = 0;  // absolute, from the "(sec.frac)" field
  std::string_view interface;     // view into the parsed line (valid while the line is)
  std::uint32_t id = 0;           // 11- or 29-bit identifier, or the error class for errors
  bool extended = false;          // 29-bit identifier
  bool remote = false;            // remote transmission request (#R)
  bool error = false;             // error frame (CAN_ERR_FLAG set in the logged ID)
  bool fd = false;                // CAN FD frame (##)
  std::uint8_t fd_flags = 0;      // CANFD_BRS / CANFD_ESI as logged
  std::uint8_t len = 0;           // payload length in bytes (for remote frames: requested DLC)
  std::uint8_t dlc = 0;           // raw DLC code (classic: len or len8_dlc 9..15; FD: code 0..15)
  std::array<std::uint8_t, 64> data{};

  // Key for per-ID maps: identifier plus kCanEffFlag for 29-bit IDs.
  [[nodiscard]] std::uint32_t key() const { return id | (extended ? kCanEffFlag : 0u); }
};

enum class LineKind {
  frame,      // a frame was parsed into `out`
  blank,      // empty or whitespace-only line: ignored, not malformed
  malformed,  // `reason` says why
};

struct LineResult {
  LineKind kind = LineKind::malformed;
  const char* reason = "";  // static string; empty unless malformed
};

// Parses one line (without or with its trailing '\n' / '\r\n') of
//   candump -l / -L:  (1797104919.519266) vcan0 123#DEADBEEF      classic
//                     (1797104919.519266) vcan0 12345678#00       extended
//                     (1797104919.519266) vcan0 123#R  / 123#R4   remote (optional DLC)
//                     (1797104919.519266) vcan0 123##1DEADBEEF    CAN FD, first nibble = flags
//                     (1797104919.519266) vcan0 20000080#0000...  error frame (CAN_ERR_FLAG)
//                     (...) vcan0 123#1122334455667788_C          classic len8_dlc
//   candump -ta:      (1797104919.519266)  vcan0  123   [4]  DE AD BE EF
//                     (1797104919.519266)  vcan0  123  [08]  ...  (FD), "remote request"
// A trailing direction/annotation token (e.g. " R" / " T" of newer candump) is accepted.
LineResult parse_candump_line(std::string_view line, Frame& out) noexcept;

// Classic DLC code -> length and CAN FD DLC code <-> length.
std::uint8_t fd_dlc_to_len(std::uint8_t dlc) noexcept;
std::uint8_t fd_len_to_dlc(std::uint8_t len) noexcept;  // smallest DLC code holding len bytes

}  // namespace imptrack::timing
