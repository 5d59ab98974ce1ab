// The SIL runtime (include/imptrack/sil/runtime.hpp).
#include "imptrack/sil/runtime.hpp"

#include <fcntl.h>
#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>

namespace imptrack::sil {

namespace {
std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the stop flag is set in a signal handler");
void on_stop_signal(int) { g_stop.store(true); }
}  // namespace

void install_stop_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  ::sigaction(SIGTERM, &sa, nullptr);
  ::sigaction(SIGINT, &sa, nullptr);
}

bool stop_requested() { return g_stop.load(); }
void request_stop() { g_stop.store(true); }

nlohmann::json to_json(const RealtimeReport& r) {
  return {{"sched_fifo", r.sched_fifo},
          {"priority", r.priority},
          {"sched_errno", r.sched_errno},
          {"mlockall", r.mlockall},
          {"mlockall_errno", r.mlockall_errno}};
}

void LaunchOptions::add_to(CLI::App& app) {
  sched_opt_ = app.add_option(
      "--sched-fifo", sched_fifo_,
      with_range("run under SCHED_FIFO at this priority (default: the normal policy; refused "
                 "without CAP_SYS_NICE or RLIMIT_RTPRIO: a warning, recorded as \"realtime\" in "
                 "the JSON output)",
                 kSchedFifoPriority));
  app.add_flag("--mlockall", mlockall_,
               "lock all current and future memory (mlockall; refused: a warning, recorded)");
  ready_opt_ = app.add_option(
      "--ready-fd", ready_fd_,
      with_range("an inherited file descriptor: when the CAN port(s) are open and the loop starts, "
                 "write \"ready\\n\" to it and close it (for a launcher)",
                 kReadyFd));
}

void LaunchOptions::check(const Checker& ck) const {
  if (sched_opt_ != nullptr && sched_opt_->count() > 0) {
    ck.integer("--sched-fifo", sched_fifo_, kSchedFifoPriority);
  }
  if (ready_opt_ != nullptr && ready_opt_->count() > 0) {
    ck.integer("--ready-fd", ready_fd_, kReadyFd);
    if (::fcntl(ready_fd_, F_GETFD) == -1) {
      ck.usage("--ready-fd " + std::to_string(ready_fd_) +
               " is not an open file descriptor (the launcher must pass it to the program)");
    }
  }
}

RealtimeReport LaunchOptions::apply_realtime(const char* prog) const {
  RealtimeReport r;
  if (sched_fifo_ > 0) {
    r.priority = sched_fifo_;
    sched_param sp{};
    sp.sched_priority = sched_fifo_;
    if (::sched_setscheduler(0, SCHED_FIFO, &sp) == 0) {
      r.sched_fifo = true;
    } else {
      r.sched_errno = errno;
      std::fprintf(stderr,
                   "%s: warning: --sched-fifo %d refused (%s): running under the normal policy\n",
                   prog, sched_fifo_, std::strerror(r.sched_errno));
    }
  }
  if (mlockall_) {
    if (::mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      r.mlockall = true;
    } else {
      r.mlockall_errno = errno;
      std::fprintf(stderr, "%s: warning: --mlockall refused (%s): memory not locked\n", prog,
                   std::strerror(r.mlockall_errno));
    }
  }
  return r;
}

void LaunchOptions::signal_ready(const char* prog) {
  if (ready_fd_ < 0) return;
  const int fd = ready_fd_;
  ready_fd_ = -1;  // once
  // A launcher that closed its end would raise SIGPIPE and kill the program: ignored for this
  // one write (the signal is synchronous to the write, so restoring the handler is exact).
  struct sigaction ign {
  }, old{};
  ign.sa_handler = SIG_IGN;
  sigemptyset(&ign.sa_mask);
  ::sigaction(SIGPIPE, &ign, &old);
  static constexpr char kLine[] = "ready\n";
  const std::size_t len = sizeof kLine - 1;
  std::size_t done = 0;
  int err = 0;
  while (done < len) {
    const ssize_t n = ::write(fd, kLine + done, len - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      err = errno;
      break;
    }
    done += static_cast<std::size_t>(n);
  }
  ::sigaction(SIGPIPE, &old, nullptr);
  ::close(fd);
  if (err != 0) {
    std::fprintf(stderr, "%s: warning: --ready-fd %d: cannot write the ready line (%s)\n", prog, fd,
                 std::strerror(err));
  }
}

hal::CanConfig can_config(const char* interface) {
  hal::CanConfig cfg;
  cfg.interface = interface;
  cfg.rcvbuf_bytes = 1 << 20;
  return cfg;
}

bool open_can_port(hal::SocketCanPort& port, const hal::CanConfig& cfg, const char* prog) {
  const hal::Status s = port.open(cfg);
  if (s.ok()) return true;
  std::fprintf(stderr, "%s: cannot open %s: %s (%s, errno %d %s)\n", prog, cfg.interface,
               hal::to_string(s.code), s.op, s.sys_errno, std::strerror(s.sys_errno));
  return false;
}

}  // namespace imptrack::sil
