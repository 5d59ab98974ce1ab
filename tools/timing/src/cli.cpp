#include "imptrack/timing/cli.hpp"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <optional>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "imptrack/timing/analyzer.hpp"
#include "imptrack/timing/busload.hpp"

namespace imptrack::timing::cli {

std::string exit_status_help() {
  return "Exit status: 0 ok; 1 the run failed (read or write error, plotting failed); 2 bad usage "
         "or bad input "
         "(an option out of range, an unreadable log, a bad DBC, --strict with malformed log "
         "lines).";
}

int run_plot_script(const char* env_override, const std::string& script,
                    const std::string& json_path, const std::string& png_path) {
  const char* env = std::getenv(env_override);
  const std::string path = env && *env ? env : script;
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    execl("/usr/bin/python3", "python3", path.c_str(), json_path.c_str(), png_path.c_str(),
          static_cast<char*>(nullptr));
    std::perror("imptrack-timing: cannot run /usr/bin/python3");
    _exit(127);
  }
  int status = 0;
  if (waitpid(pid, &status, 0) < 0) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

int parse_args(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    std::fprintf(stderr, "%s: %s\nRun with --help for the options.\n", app.get_name().c_str(),
                 e.what());
    return kExitUsage;
  }
  return -1;
}

namespace {
std::string trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return std::string(s);
}

bool to_double(std::string_view s, double& v) {
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc{} && p == s.data() + s.size() && std::isfinite(v);
}

std::string range_text(double lo, Bound lb, double hi, Bound hb, std::string_view unit) {
  const std::string u = unit.empty() ? "" : fmt::format(" {}", unit);
  if (std::isinf(hi))
    return fmt::format("a finite number {} {}{}", lb == Bound::open ? ">" : ">=", lo, u);
  return fmt::format("a number in {}{}, {}{}{}", lb == Bound::open ? "(" : "[", lo, hi,
                     hb == Bound::open ? ")" : "]", u);
}
}  // namespace

double parse_number(std::string_view option, std::string_view text, double lo, Bound lo_bound,
                    double hi, Bound hi_bound, std::string_view unit) {
  const std::string t = trim(text);
  double v = 0;
  const bool ok = to_double(t, v) && (lo_bound == Bound::open ? v > lo : v >= lo) &&
                  (hi_bound == Bound::open ? v < hi : v <= hi);
  if (!ok)
    throw UsageError(fmt::format("{}: '{}' is not valid; expected {}", option, t,
                                 range_text(lo, lo_bound, hi, hi_bound, unit)));
  return v;
}

std::uint64_t parse_count(std::string_view option, std::string_view text, std::uint64_t lo,
                          std::uint64_t hi) {
  const std::string t = trim(text);
  std::uint64_t v = 0;
  const auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || ec != std::errc{} || p != t.data() + t.size() || v < lo || v > hi)
    throw UsageError(
        fmt::format("{}: '{}' is not valid; expected an integer in {}..{}", option, t, lo, hi));
  return v;
}

double parse_bitrate_option(std::string_view option, std::string_view text) {
  const std::string t = trim(text);
  std::string_view s = t;
  double mult = 1.0;
  if (!s.empty() && (s.back() == 'k' || s.back() == 'K')) mult = 1e3;
  else if (!s.empty() && (s.back() == 'm' || s.back() == 'M')) mult = 1e6;
  if (mult != 1.0) s.remove_suffix(1);
  double v = 0;
  if (!to_double(s, v) || !(v * mult >= kMinBitrate && v * mult <= kMaxBitrate))
    throw UsageError(
        fmt::format("{}: '{}' is not valid; expected a bit rate in bit/s from 10k to 8M (e.g. "
                    "125k, 500000, 1M, 2.5M)",
                    option, t));
  return v * mult;
}

std::uint32_t parse_id_option(std::string_view option, std::string_view text) {
  try {
    return parse_id_key(trim(text));
  } catch (const std::exception&) {
    throw UsageError(fmt::format(
        "{}: '{}' is not a CAN ID; expected hexadecimal, 0x000..0x7FF standard or up to 0x1FFFFFFF "
        "extended (8 digits or an 'x' suffix)",
        option, trim(text)));
  }
}

void check_output_path(std::string_view option, const std::string& path) {
  if (path.empty()) throw UsageError(fmt::format("{}: empty file name", option));
  if (path.back() == '/')
    throw UsageError(fmt::format("{}: '{}' is a directory; expected a file name", option, path));
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode))
      throw UsageError(fmt::format("{}: '{}' is a directory; expected a file name", option, path));
    if (!S_ISREG(st.st_mode))
      throw UsageError(
          fmt::format("{}: '{}' exists and is not a regular file (device, FIFO or socket); "
                      "expected a file name",
                      option, path));
  }
  const auto slash = path.rfind('/');
  const std::string dir =
      slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
    throw UsageError(fmt::format("{}: directory '{}' does not exist", option, dir));
  if (::access(dir.c_str(), W_OK) != 0)
    throw UsageError(
        fmt::format("{}: cannot write in directory '{}': {}", option, dir, std::strerror(errno)));
}

PendingFile::PendingFile(std::string path, std::string_view suffix) : path_(std::move(path)) {
  const auto slash = path_.rfind('/');
  const std::string dir = slash == std::string::npos ? "" : path_.substr(0, slash + 1);
  const std::string base = slash == std::string::npos ? path_ : path_.substr(slash + 1);
  std::string templ = dir + "." + base + ".tmp-XXXXXX" + std::string(suffix);
  const int fd = ::mkstemps(templ.data(), static_cast<int>(suffix.size()));
  if (fd >= 0) {
    const mode_t mask = ::umask(0);  // mkstemps makes 0600; give the file the usual mode
    ::umask(mask);
    ::fchmod(fd, 0666 & ~mask);
    ::close(fd);
    temp_ = templ;
  }
}

PendingFile::~PendingFile() {
  if (!committed_ && !temp_.empty()) ::unlink(temp_.c_str());
}

bool PendingFile::write(std::string_view content, std::string& error) {
  if (temp_.empty()) {
    error =
        fmt::format("cannot create a temporary file beside '{}': {}", path_, std::strerror(errno));
    return false;
  }
  std::FILE* f = std::fopen(temp_.c_str(), "wb");
  if (!f) {
    error = fmt::format("cannot write '{}': {}", temp_, std::strerror(errno));
    return false;
  }
  const bool ok = std::fwrite(content.data(), 1, content.size(), f) == content.size() &&
                  std::fflush(f) == 0 && ::fsync(fileno(f)) == 0;
  const int err = errno;
  if (std::fclose(f) != 0 || !ok) {
    error = fmt::format("cannot write '{}': {}", path_, std::strerror(ok ? errno : err));
    return false;
  }
  return true;
}

bool PendingFile::commit(std::string& error) {
  if (temp_.empty() || ::rename(temp_.c_str(), path_.c_str()) != 0) {
    error = fmt::format("cannot create '{}': {}", path_, std::strerror(errno));
    return false;
  }
  committed_ = true;
  return true;
}

int write_outputs(std::string_view program, const std::string& json_text,
                  const std::string& json_path, const std::string& plot_path,
                  const char* plot_env_override, const std::string& plot_script) {
  std::string err;
  std::optional<PendingFile> js, png;
  if (!json_path.empty() || !plot_path.empty()) {
    js.emplace(json_path.empty() ? plot_path + ".json" : json_path, ".json");
    if (!js->write(json_text, err)) {
      fmt::print(stderr, "{}: --json: {}\n", program, err);
      return kExitFailed;
    }
  }
  if (!plot_path.empty()) {
    png.emplace(plot_path, ".png");
    const int rc = png->temp_path().empty() ? -1
                                            : run_plot_script(plot_env_override, plot_script,
                                                              js->temp_path(), png->temp_path());
    if (rc != 0) {
      fmt::print(stderr, "{}: --plot: plotting failed (status {}); no file written\n", program, rc);
      return kExitFailed;
    }
    if (!png->commit(err)) {
      fmt::print(stderr, "{}: --plot: {}\n", program, err);
      return kExitFailed;
    }
  }
  if (!json_path.empty() && !js->commit(err)) {
    fmt::print(stderr, "{}: --json: {}\n", program, err);
    return kExitFailed;
  }
  return kExitOk;
}

}  // namespace imptrack::timing::cli
