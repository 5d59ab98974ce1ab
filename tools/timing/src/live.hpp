// Live mode of imptrack-timing: analyse a candump stream as it arrives (`candump -L vcan0 |
// imptrack-timing - --live 1`), print a one-line summary at a wall-clock interval, and stop at
// end of stream or on SIGINT / SIGTERM (Ctrl-C on the pipeline) so the caller prints the final
// report of everything read.
//
// Why not the batch reader: fread() on a pipe blocks until its whole buffer is full, so a
// 1000-frame/s stream would be seen in 1 MiB steps and an interrupt would lose the buffered
// part. Here the descriptor is polled and read as bytes arrive.
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>
#include <string_view>

#include "imptrack/timing/analyzer.hpp"

namespace imptrack::timing::live {

inline constexpr double kMinIntervalS = 0.1;
inline constexpr double kMaxIntervalS = 3600.0;

// "" if `seconds` is a usable --live interval, else the one-line reason (for exit status 2).
std::string check_interval(double seconds);

// Called for every complete line (1-based number); `over_long` for a line longer than 64 KiB,
// whose text is dropped (the batch reader's convention).
using LineFn = std::function<void(std::string_view line, std::uint64_t line_no, bool over_long)>;

struct Result {
  bool read_error = false;  // read() failed (not EOF, not an interrupt)
  int signal = 0;           // SIGINT / SIGTERM that ended the stream, 0 at end of file
  std::uint64_t summaries = 0;
};

// Reads `fd` until end of file or SIGINT/SIGTERM (handlers installed for the duration; after a
// signal, what is already in the pipe is still read, without waiting for more). Every
// `interval_s` seconds of wall-clock time one summary line of `an` goes to `summary_out`.
Result run(int fd, double interval_s, const Analyzer& an, const LineFn& on_line,
           std::uint64_t& too_long, std::FILE* summary_out);

// The summary line for the report `now` (cumulative) against the previous one `before` taken
// `dt_s` seconds earlier (null before the first): frames and rates in the interval, per-ID rates,
// latency, loss, malformed lines. Exposed for testing.
std::string summary_line(const nlohmann::json& now, const nlohmann::json& before, double elapsed_s,
                         double dt_s);

}  // namespace imptrack::timing::live
