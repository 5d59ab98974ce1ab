// libFuzzer target: the candump log line parser of imptrack-timing. The input is one line (any
// bytes). Invariants (a violation traps): the parser returns, the interface view lies inside
// the input, a frame's length fits its data array and its kind is consistent.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "imptrack/timing/candump.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  imptrack::timing::Frame f;
  const auto r = imptrack::timing::parse_candump_line(line, f);
  if (r.kind == imptrack::timing::LineKind::frame) {
    if (f.len > f.data.size()) __builtin_trap();
    if (!f.interface.empty() &&
        (f.interface.data() < line.data() ||
         f.interface.data() + f.interface.size() > line.data() + line.size())) {
      __builtin_trap();
    }
    if (!f.fd && !f.remote && !f.error && f.len > 8) __builtin_trap();
  }
  if (r.kind == imptrack::timing::LineKind::malformed && r.reason == nullptr) __builtin_trap();
  return 0;
}
