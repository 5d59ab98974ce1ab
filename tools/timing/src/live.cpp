// Live mode of imptrack-timing (see live.hpp).
#include "live.hpp"
#include "imptrack/timing/line_reader.hpp"  // kMaxLogLine: the batch reader's line limit

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstring>
#include <ctime>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fmt/format.h>

namespace imptrack::timing::live {

namespace {

// Self-pipe: the handler only writes one byte, so a signal that arrives just before poll() is
// not lost (poll sees the pipe readable).
int g_sig_pipe[2] = {-1, -1};
volatile std::sig_atomic_t g_signal = 0;

extern "C" void on_signal(int sig) {
  const int saved = errno;
  g_signal = sig;
  const char b = 1;
  [[maybe_unused]] const ssize_t n = ::write(g_sig_pipe[1], &b, 1);
  errno = saved;
}

double now_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Splits bytes into lines exactly as the batch reader does (bounded memory).
class LineSplitter {
 public:
  LineSplitter(const LineFn& fn, std::uint64_t& too_long) : fn_(fn), too_long_(too_long) {}
  void feed(const char* p, std::size_t n) {
    std::size_t start = 0;
    for (;;) {
      const void* nl = std::memchr(p + start, '\n', n - start);
      if (!nl) break;
      const auto pos = static_cast<std::size_t>(static_cast<const char*>(nl) - p);
      ++line_no_;
      if (skipping_) {
        skipping_ = false;
        ++too_long_;
        fn_(std::string_view{}, line_no_, true);
      } else if (buf_.empty()) {
        fn_(std::string_view(p + start, pos - start), line_no_, false);
      } else {
        buf_.append(p + start, pos - start);
        fn_(std::string_view(buf_), line_no_, false);
        buf_.clear();
      }
      start = pos + 1;
    }
    if (!skipping_) {
      buf_.append(p + start, n - start);
      if (buf_.size() > kMaxLogLine) {
        skipping_ = true;
        buf_.clear();
      }
    }
  }
  void finish() {  // a last line without its newline
    if (skipping_) {
      ++line_no_;
      ++too_long_;
      fn_(std::string_view{}, line_no_, true);
    } else if (!buf_.empty()) {
      ++line_no_;
      fn_(std::string_view(buf_), line_no_, false);
    }
    buf_.clear();
    skipping_ = false;
  }

 private:
  const LineFn& fn_;
  std::uint64_t& too_long_;
  std::string buf_;
  std::uint64_t line_no_ = 0;
  bool skipping_ = false;
};

std::uint64_t u64(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number_unsigned() ? it->get<std::uint64_t>() : 0;
}

}  // namespace

std::string check_interval(double seconds) {
  if (!std::isfinite(seconds) || seconds < kMinIntervalS || seconds > kMaxIntervalS)
    return fmt::format(
        "--live: the summary interval must be a number of seconds in [{}, {}], got {}",
        kMinIntervalS, kMaxIntervalS, seconds);
  return {};
}

std::string summary_line(const nlohmann::json& now, const nlohmann::json& before, double elapsed_s,
                         double dt_s) {
  const std::uint64_t frames = u64(now, "frames");
  const std::uint64_t frames_before = before.is_object() ? u64(before, "frames") : 0;
  const double per_s =
      dt_s > 0 ? static_cast<double>(frames - std::min(frames, frames_before)) / dt_s : 0.0;
  std::string o =
      fmt::format("imptrack-timing: live {:.1f} s: {} frames, {:.0f}/s", elapsed_s, frames, per_s);

  // Per ID: frames per second of wall-clock time over the interval, busiest first.
  struct Row {
    std::string id, name;
    double hz;
  };
  std::vector<Row> rows;
  for (const auto& [key, j] : now["ids"].items()) {
    std::uint64_t prev = 0;
    if (before.is_object() && before["ids"].contains(key)) prev = u64(before["ids"][key], "count");
    const std::uint64_t c = u64(j, "count");
    if (c <= prev) continue;
    rows.push_back({key, j.value("name", std::string{}),
                    dt_s > 0 ? static_cast<double>(c - prev) / dt_s : 0.0});
  }
  std::stable_sort(rows.begin(), rows.end(),
                   [](const Row& a, const Row& b) { return a.hz > b.hz; });
  constexpr std::size_t kShown = 6;
  if (!rows.empty()) {
    o += " |";
    for (std::size_t i = 0; i < rows.size() && i < kShown; ++i)
      o += fmt::format("{} {}{}{} {:.0f} Hz", i ? "," : "", rows[i].id,
                       rows[i].name.empty() ? "" : " ", rows[i].name, rows[i].hz);
    if (rows.size() > kShown) o += fmt::format(", +{} IDs", rows.size() - kShown);
  } else {
    o += " | no frames in the last interval";
  }
  const auto& lat = now["latency_us"];
  if (u64(lat, "count") > 0)
    o += fmt::format(" | latency p50 {:.0f} p99 {:.0f} max {:.0f} us", lat["p50"].get<double>(),
                     lat["p99"].get<double>(), lat["max"].get<double>());
  o += fmt::format(" | lost {} dup {} ooo {}", u64(now, "lost"), u64(now, "duplicates"),
                   u64(now, "out_of_order"));
  if (const auto it = now.find("bus_load"); it != now.end() && frames > 1)
    o += fmt::format(" | bus {:.1f} %", (*it)["total_percent"].get<double>());
  if (const std::uint64_t bad = u64(now, "malformed_lines"))
    o += fmt::format(" | malformed {}", bad);
  return o;
}

Result run(int fd, double interval_s, const Analyzer& an, const LineFn& on_line,
           std::uint64_t& too_long, std::FILE* summary_out) {
  Result res;
  g_signal = 0;
  if (::pipe2(g_sig_pipe, O_CLOEXEC | O_NONBLOCK) != 0) {
    res.read_error = true;
    return res;
  }
  struct sigaction sa {
  }, old_int{}, old_term{};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: poll/read return EINTR
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);

  // A pipe holds 64 KiB by default, about 0.6 s of a 1 kHz SIL's candump lines: a reader that is
  // not scheduled for longer (a loaded machine, a TCG guest) blocks candump, whose socket then
  // overflows and the kernel drops frames. 1 MiB (the unprivileged limit) covers about 9 s.
  if (struct stat st{}; ::fstat(fd, &st) == 0 && S_ISFIFO(st.st_mode))
    ::fcntl(fd, F_SETPIPE_SZ, 1 << 20);

  LineSplitter lines(on_line, too_long);
  std::vector<char> chunk(1 << 16);
  const double t0 = now_s();
  double next = t0 + interval_s, last_t = t0;
  nlohmann::json last;  // null until the first summary
  auto summarise = [&](double t) {
    nlohmann::json r = an.report();
    const std::string s = summary_line(r, last, t - t0, t - last_t);
    std::fprintf(summary_out, "%s\n", s.c_str());
    std::fflush(summary_out);
    last = std::move(r);
    last_t = t;
    ++res.summaries;
  };

  bool eof = false;
  while (!eof && g_signal == 0) {
    const double t = now_s();
    if (t >= next) {
      summarise(t);
      next += interval_s;
      if (next <= t) next = t + interval_s;  // fell behind (a long read): no burst of summaries
      continue;
    }
    pollfd p[2] = {{fd, POLLIN, 0}, {g_sig_pipe[0], POLLIN, 0}};
    const int wait_ms = std::max(1, static_cast<int>(std::ceil((next - t) * 1000.0)));
    const int rc = ::poll(p, 2, wait_ms);
    if (rc < 0) {
      if (errno == EINTR) continue;
      res.read_error = true;
      break;
    }
    if (p[1].revents) break;  // a signal: drain below
    if (p[0].revents & (POLLIN | POLLHUP | POLLERR)) {
      const ssize_t n = ::read(fd, chunk.data(), chunk.size());
      if (n > 0) {
        lines.feed(chunk.data(), static_cast<std::size_t>(n));
      } else if (n == 0) {
        eof = true;
      } else if (errno != EINTR && errno != EAGAIN) {
        res.read_error = true;
        break;
      }
    }
  }
  if (!eof && !res.read_error) {
    // Interrupted: take what the writer already put in the pipe (Ctrl-C stops candump too),
    // without waiting for more than a moment.
    const int fl = ::fcntl(fd, F_GETFL);
    if (fl >= 0) ::fcntl(fd, F_SETFL, fl | O_NONBLOCK);
    const double until = now_s() + 0.5;
    for (;;) {
      const ssize_t n = ::read(fd, chunk.data(), chunk.size());
      if (n > 0) {
        lines.feed(chunk.data(), static_cast<std::size_t>(n));
        if (now_s() > until) break;  // a writer that keeps going: stop anyway
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno == EAGAIN) {
        // The writer may still be flushing its last buffer as it exits.
        if (now_s() > until) break;
        pollfd p{fd, POLLIN, 0};
        if (::poll(&p, 1, 50) == 0) break;
        continue;
      }
      break;  // EOF or error
    }
    if (fl >= 0) ::fcntl(fd, F_SETFL, fl);
  }
  lines.finish();
  res.signal = g_signal;

  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  ::close(g_sig_pipe[0]);
  ::close(g_sig_pipe[1]);
  g_sig_pipe[0] = g_sig_pipe[1] = -1;
  return res;
}

}  // namespace imptrack::timing::live
