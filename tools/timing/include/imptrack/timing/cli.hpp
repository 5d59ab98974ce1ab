// The command-line contract of imptrack-timing, shared by its subcommands: option values checked
// before any work starts (one-line message naming the option and the allowed form or range),
// output files written all-or-nothing, and the exit codes.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace CLI {
class App;
}

namespace imptrack::timing::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed =
    1;  // the run failed (read/write error, plot failed) or a requirement was missed
inline constexpr int kExitUsage = 2;  // bad usage or bad input

// The exit-code paragraph of every --help.
std::string exit_status_help();

// Bad usage or bad input: main prints "imptrack-timing: <what>" and exits with kExitUsage.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Parses argv with CLI11; returns -1 to go on, or the exit status: 0 for --help, kExitUsage for
// any parse error (CLI11's own codes 104-114 are not used), with CLI11's message on stderr.
int parse_args(CLI::App& app, int argc, char** argv);

enum class Bound { open, closed };
// A finite decimal number in [lo, hi] (or (lo, hi] etc.); NaN, inf, trailing characters are
// refused.
double parse_number(std::string_view option, std::string_view text, double lo, Bound lo_bound,
                    double hi, Bound hi_bound, std::string_view unit = "");
// An integer count in [lo, hi].
std::uint64_t parse_count(std::string_view option, std::string_view text, std::uint64_t lo,
                          std::uint64_t hi);
// A bit rate: "500k", "1M", "250000", "2.5M", within kMinBitrate..kMaxBitrate (busload.hpp).
double parse_bitrate_option(std::string_view option, std::string_view text);
// A CAN ID ("0x101", "101", "18FF0001x"): see parse_id_key (analyzer.hpp).
std::uint32_t parse_id_option(std::string_view option, std::string_view text);

// Runs `/usr/bin/python3 SCRIPT JSON PNG` (a plot script) and returns its exit status, -1 if it
// could not run or died of a signal. `env_override` names an environment variable that, when set,
// replaces `script` (a user's own plot script).
int run_plot_script(const char* env_override, const std::string& script,
                    const std::string& json_path, const std::string& png_path);

// An output path must be creatable: not a directory, not an existing non-regular file (a device,
// a FIFO), in an existing, writable directory. Checked before the work starts.
void check_output_path(std::string_view option, const std::string& path);

// A file written under a temporary name in the destination's directory and renamed onto it by
// commit(); destroyed without commit(), the temporary file is removed. `suffix` keeps the
// extension for tools that look at it (".png").
class PendingFile {
 public:
  PendingFile(std::string path, std::string_view suffix = "");
  ~PendingFile();
  PendingFile(const PendingFile&) = delete;
  PendingFile& operator=(const PendingFile&) = delete;
  [[nodiscard]] const std::string& temp_path() const { return temp_; }
  [[nodiscard]] const std::string& path() const { return path_; }
  // Writes `content` to the temporary file; false (and `error`) on any failure.
  bool write(std::string_view content, std::string& error);
  // Renames the temporary file onto the destination; false (and `error`) on failure.
  bool commit(std::string& error);

 private:
  std::string path_, temp_;
  bool committed_ = false;
};

// A report's outputs, all or nothing: the JSON to `json_path` (if not empty) and the plot to
// `plot_path` (if not empty; drawn by run_plot_script from the temporary JSON), each under a
// temporary name until both are complete. Returns kExitOk, or kExitFailed with the reason on
// stderr after "<program>: ".
int write_outputs(std::string_view program, const std::string& json_text,
                  const std::string& json_path, const std::string& plot_path,
                  const char* plot_env_override, const std::string& plot_script);

}  // namespace imptrack::timing::cli
