// The SIL runtime shared by imptrack-plant, imptrack-fw-sil and imptrack-fault-proxy: what every
// SIL program does the same way around its own loop (sil/common/README.md has the contract).
//
//   - stop signals: SIGTERM and SIGINT set one flag, stop_requested(); loops poll it at least
//     every 100 ms and end with their normal output;
//   - launch options, registered by one call (LaunchOptions::add_to): --sched-fifo PRIO,
//     --mlockall, --ready-fd FD. SCHED_FIFO and mlockall are applied after option validation;
//     a refusal (EPERM, RLIMIT_RTPRIO, RLIMIT_MEMLOCK) is one warning line, recorded in the
//     program's JSON as "realtime", never fatal. The ready line is written once the program's
//     CAN port(s) are open and it is about to enter its loop, so a launcher waits for it
//     instead of sleeping;
//   - the SocketCAN port opened with the one error message and exit 125, a protocol payload sent
//     as one CanFrame, an idle timeout on the monotonic clock.
// Output files (all or nothing) and the option checks are cli.hpp's.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "imptrack/hal/can.hpp"
#include "imptrack/hal/clock.hpp"
#include "imptrack/hal/socketcan.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/sil/cli.hpp"

namespace imptrack::sil {

// ---- stop signals -------------------------------------------------------------------------

// SIGTERM and SIGINT set the stop flag (the handler does nothing else: async-signal-safe).
// Installed with SA_RESTART, as std::signal does on glibc: a blocking wait still returns within
// its own timeout, and every loop bounds its waits (100 ms) to look at the flag.
void install_stop_handlers();
bool stop_requested();
void request_stop();  // what the handler does; for an in-process caller and tests

// ---- real-time and launch options ----------------------------------------------------------

inline constexpr Range kSchedFifoPriority{1, 99, ""};
// The fd must be inherited and not stdin/stdout/stderr (a ready line in the program's output
// would be taken for output, and the launcher could not tell it from a crash message).
inline constexpr Range kReadyFd{3, 2147483647, ""};

// What was asked for and what the kernel granted; written into each program's JSON as
// "realtime": {"sched_fifo", "priority", "sched_errno", "mlockall", "mlockall_errno"}.
struct RealtimeReport {
  bool sched_fifo = false;  // SCHED_FIFO granted
  int priority = 0;         // the priority asked for (0: not asked)
  int sched_errno = 0;      // why it was refused (0: granted or not asked)
  bool mlockall = false;    // mlockall(MCL_CURRENT | MCL_FUTURE) granted
  int mlockall_errno = 0;
};

nlohmann::json to_json(const RealtimeReport& r);

class LaunchOptions {
 public:
  // --sched-fifo, --mlockall and --ready-fd on `app`, documented with their ranges.
  void add_to(CLI::App& app);
  // After Checker::parse: exits 2 with one line on a value out of range or a --ready-fd that is
  // not an open file descriptor.
  void check(const Checker& ck) const;
  // SCHED_FIFO and mlockall as asked; each refusal is one line "PROG: warning: ..." on stderr.
  RealtimeReport apply_realtime(const char* prog) const;
  // Writes exactly "ready\n" to --ready-fd and closes it; does nothing without --ready-fd or
  // after the first call. A launcher that went away (EPIPE) costs one warning line, not the run.
  void signal_ready(const char* prog);

  int sched_fifo_priority() const { return sched_fifo_; }
  bool mlockall() const { return mlockall_; }
  int ready_fd() const { return ready_fd_; }

 private:
  int sched_fifo_ = 0;  // 0: not asked
  bool mlockall_ = false;
  int ready_fd_ = -1;
  CLI::Option* sched_opt_ = nullptr;
  CLI::Option* ready_opt_ = nullptr;
};

// ---- the CAN port ------------------------------------------------------------------------------

// The SIL's port settings: a 1 MiB receive buffer (a lockstep peer can be descheduled for a
// while; the kernel's default holds a few hundred frames), everything else the HAL's default.
hal::CanConfig can_config(const char* interface);

// Opens `port`; on failure prints "PROG: cannot open IFACE: WHAT (OP, errno N TEXT)" and returns
// false: the caller exits kExitBus (125).
bool open_can_port(hal::SocketCanPort& port, const hal::CanConfig& cfg, const char* prog);

// One protocol payload (kFrameLen bytes) as a classic data frame with `id`.
inline hal::CanFrame payload_frame(std::uint32_t id, const protocol::Payload& p) {
  hal::CanFrame f;
  f.id = id;
  f.len = protocol::kFrameLen;
  std::memcpy(f.data.data(), p, protocol::kFrameLen);
  return f;
}

// Sends a payload on any CAN port; false when the port refused it (the caller counts).
template <hal::CanPort Port>
bool send_payload(Port& port, std::uint32_t id, const protocol::Payload& p) {
  return port.send(payload_frame(id, p)).ok();
}

// ---- idle timeout ------------------------------------------------------------------------------

// "No frame for this long": touch() on every received frame, expired() where the loop decides.
class IdleTimeout {
 public:
  explicit IdleTimeout(double seconds)
      : idle_ns_(static_cast<std::int64_t>(seconds * 1e9)), last_ns_(hal::monotonic_ns()) {}
  void touch() { last_ns_ = hal::monotonic_ns(); }
  void touch(std::int64_t now_ns) { last_ns_ = now_ns; }
  bool expired() const { return expired(hal::monotonic_ns()); }
  bool expired(std::int64_t now_ns) const { return now_ns - last_ns_ > idle_ns_; }
  std::int64_t last_ns() const { return last_ns_; }

 private:
  std::int64_t idle_ns_;
  std::int64_t last_ns_;
};

}  // namespace imptrack::sil
