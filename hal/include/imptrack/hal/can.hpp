// The CAN seam of the HAL: the project's own frame type, status values, receive metadata,
// filters and statistics, shared by every CAN backend. No OS or kernel header here: the
// SocketCAN backend (hal/socketcan/, the only file including <linux/can.h>) and the fake bus for
// unit tests (hal/fake/) translate to and from these types.
//
// Backends are chosen at build time by linking one library (imptrack::hal_socketcan or
// imptrack::hal_fake) and naming its port type; code generic over the bus is a template
// constrained by the CanPort concept below, so the hot path has no virtual dispatch.
//
// Freestanding-friendly: no heap, no exceptions, no RTTI.
#pragma once

#include <array>
#include <concepts>
#include <cstddef>
#include <cstdint>

namespace imptrack::hal {

inline constexpr std::uint32_t kStdIdMask = 0x7FFu;       // 11-bit identifier
inline constexpr std::uint32_t kExtIdMask = 0x1FFFFFFFu;  // 29-bit identifier
inline constexpr std::uint8_t kClassicMaxLen = 8;

// Error-frame classes (the id of an error frame; same bit values as <linux/can/error.h>).
namespace can_err {
inline constexpr std::uint32_t kTxTimeout = 0x001u;
inline constexpr std::uint32_t kLostArbitration = 0x002u;
inline constexpr std::uint32_t kController = 0x004u;
inline constexpr std::uint32_t kProtocol = 0x008u;
inline constexpr std::uint32_t kTransceiver = 0x010u;
inline constexpr std::uint32_t kNoAck = 0x020u;
inline constexpr std::uint32_t kBusOff = 0x040u;
inline constexpr std::uint32_t kBusError = 0x080u;
inline constexpr std::uint32_t kRestarted = 0x100u;
inline constexpr std::uint32_t kAll = 0x1FFFFFFFu;
}  // namespace can_err

// A classic CAN frame (FD may be added later as a separate type with len up to 64).
struct CanFrame {
  std::uint32_t id = 0;   // 11-bit (extended == false) or 29-bit identifier; error class if error
  bool extended = false;  // 29-bit identifier
  bool rtr = false;       // remote transmission request (no data)
  bool error = false;     // error frame reported by the controller/driver (receive only)
  std::uint8_t len = 0;   // payload length 0..8 (the DLC of classic CAN)
  std::array<std::uint8_t, 8> data{};
};

constexpr bool operator==(const CanFrame& a, const CanFrame& b) noexcept {
  if (a.id != b.id || a.extended != b.extended || a.rtr != b.rtr || a.error != b.error ||
      a.len != b.len) {
    return false;
  }
  for (std::size_t i = 0; i < a.len && i < a.data.size(); ++i) {
    if (a.data[i] != b.data[i]) return false;
  }
  return true;
}

// True if the frame can be transmitted: length <= 8, identifier fits 11/29 bits, no error flag.
constexpr bool is_valid_tx(const CanFrame& f) noexcept {
  if (f.error || f.len > kClassicMaxLen) return false;
  return f.extended ? (f.id & ~kExtIdMask) == 0 : (f.id & ~kStdIdMask) == 0;
}

// Error values. Every failure keeps the errno that caused it (0 if none) and the operation.
enum class Errc : std::uint8_t {
  kOk = 0,
  kTimeout,          // nothing arrived before the timeout/deadline (not an error of the bus)
  kInvalidArgument,  // bad interface name, invalid frame to send, bad config
  kNoSuchInterface,  // the named interface does not exist (ENODEV)
  kNotCanInterface,  // the interface exists but is not a CAN interface
  kInterfaceDown,    // the interface is (or went) down (ENETDOWN)
  kNotSupported,     // the kernel has no CAN (AF_CAN/CAN_RAW unavailable): use sil/bus/with-vcan
  kPermission,       // EPERM/EACCES
  kBufferFull,       // send still failing with ENOBUFS/EAGAIN after the bounded retries
  kBadFrame,         // received a frame with a wrong size or length field (counted, dropped)
  kNotOpen,          // operation on a closed port
  kInterrupted,      // a signal interrupted a wait and the caller asked not to retry
  kSystem,           // any other failing syscall: see sys_errno and op
};

constexpr const char* to_string(Errc e) noexcept {
  switch (e) {
    case Errc::kOk: return "ok";
    case Errc::kTimeout: return "timeout";
    case Errc::kInvalidArgument: return "invalid argument";
    case Errc::kNoSuchInterface: return "no such interface";
    case Errc::kNotCanInterface: return "not a CAN interface";
    case Errc::kInterfaceDown: return "interface down";
    case Errc::kNotSupported: return "kernel has no SocketCAN (run under sil/bus/with-vcan)";
    case Errc::kPermission: return "permission denied";
    case Errc::kBufferFull: return "transmit buffer full after retries";
    case Errc::kBadFrame: return "bad frame size";
    case Errc::kNotOpen: return "not open";
    case Errc::kInterrupted: return "interrupted";
    case Errc::kSystem: return "system error";
  }
  return "unknown";
}

// A status value: the error, the errno behind it, and the operation that failed (a string
// literal such as "socket", "bind", "setsockopt(CAN_RAW_FILTER)").
struct [[nodiscard]] Status {
  Errc code = Errc::kOk;
  int sys_errno = 0;
  const char* op = "";

  constexpr bool ok() const noexcept { return code == Errc::kOk; }
  constexpr explicit operator bool() const noexcept { return ok(); }
  static constexpr Status success() noexcept { return {}; }
};

// Metadata of one received frame.
struct RxInfo {
  // Kernel receive timestamp (SO_TIMESTAMPNS, else SO_TIMESTAMP): CLOCK_REALTIME nanoseconds,
  // the clock candump prints. has_timestamp is false if the kernel gave none.
  std::int64_t timestamp_ns = 0;
  bool has_timestamp = false;
  // Kernel drop counter of this socket (SO_RXQ_OVFL): frames dropped because the receive queue
  // was full, cumulative since open, as it stood when this frame was queued (so the frames
  // already queued when a drop happens still carry the older value). has_drop_count is false
  // if the counter is not available (option refused).
  std::uint32_t kernel_drops = 0;
  bool has_drop_count = false;
};

// Acceptance filter with CAN_RAW_FILTER semantics: a frame passes if
// (frame.id & mask) == (id & mask) and, when match_extended, frame.extended == extended;
// inverted negates the match. An empty filter list accepts every data frame.
struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = kStdIdMask;
  bool extended = false;
  bool match_extended = true;  // compare the extended flag too (CAN_EFF_FLAG in the mask)
  bool inverted = false;
};

constexpr bool filter_matches(const CanFilter& f, const CanFrame& frame) noexcept {
  bool m = (frame.id & f.mask) == (f.id & f.mask);
  if (f.match_extended) m = m && (frame.extended == f.extended);
  return f.inverted ? !m : m;
}

// Counters kept by every backend (monotonic since open).
struct CanStats {
  std::uint64_t tx_frames = 0;   // frames handed to the kernel/bus
  std::uint64_t tx_retries = 0;  // ENOBUFS/EAGAIN retries
  std::uint64_t tx_failed = 0;   // sends given up after the bounded retries (kBufferFull)
  std::uint64_t rx_frames = 0;   // data frames received (error frames not included)
  std::uint64_t rx_error_frames = 0;
  std::uint64_t rx_bad_frames = 0;      // wrong size / length field: dropped
  std::uint32_t rx_kernel_drops = 0;    // latest SO_RXQ_OVFL value (cumulative kernel drops)
  std::uint64_t rx_interface_down = 0;  // ENETDOWN seen on receive or send
};

inline constexpr std::size_t kMaxFilters = 16;

// Options for opening a port.
struct CanConfig {
  const char* interface = "vcan0";
  const CanFilter* filters = nullptr;  // optional, up to kMaxFilters
  std::size_t filter_count = 0;
  std::uint32_t error_mask = can_err::kAll;  // error classes to receive (0: no error frames)
  bool receive_own = false;                  // CAN_RAW_RECV_OWN_MSGS
  bool loopback = true;        // CAN_RAW_LOOPBACK (other sockets on this host see our frames)
  bool require_up = true;      // open fails with kInterfaceDown if the interface is down
  int rcvbuf_bytes = 0;        // SO_RCVBUF (0: kernel default)
  int sndbuf_bytes = 0;        // SO_SNDBUF (0: kernel default)
  unsigned send_retries = 20;  // bounded retries on ENOBUFS/EAGAIN
  std::int64_t send_retry_wait_ns = 100'000;  // wait between retries (poll POLLOUT / sleep)
};

// What every CAN port offers. Timeouts in nanoseconds: < 0 waits forever, 0 polls.
template <class P>
concept CanPort = requires(P p, const P cp, const CanFrame& f, CanFrame& out, RxInfo& info,
                           std::int64_t t) {
  { p.send(f) } -> std::same_as<Status>;
  { p.receive(out, info, t) } -> std::same_as<Status>;
  { cp.stats() } -> std::same_as<const CanStats&>;
  { cp.is_open() } -> std::same_as<bool>;
};

}  // namespace imptrack::hal
