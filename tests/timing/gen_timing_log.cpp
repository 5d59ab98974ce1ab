// Writes a synthetic candump -l log of the control loop (REFERENCE, SENSOR, COMMAND per cycle)
// for the performance measurement: timing_gen_log CYCLES OUT.log [PERIOD_US]
// Deterministic pseudo-random jitter (+-20 us) and latency (150..450 us), a lost sensor frame
// every 10000 cycles. Streams: constant memory.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "synthetic_log.hpp"

using namespace imptrack::timing::testing;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s CYCLES OUT.log [PERIOD_US]\n", argv[0]);
    return 2;
  }
  const long long cycles = std::atoll(argv[1]);
  const long long period_ns = (argc > 3 ? std::atoll(argv[3]) : 1000) * 1000;
  std::FILE* out = std::fopen(argv[2], "w");
  if (!out) {
    std::perror(argv[2]);
    return 1;
  }
  std::uint32_t x = 12345;
  auto rnd = [&] { return x = x * 1664525u + 1013904223u; };
  const std::int64_t t0 = 1'797'104'919'000'000'000;
  std::string buf;
  for (long long k = 0; k < cycles; ++k) {
    const std::int64_t t =
        t0 + k * period_ns + static_cast<std::int64_t>(rnd() % 41) * 1000 - 20000;
    const auto c = static_cast<unsigned>(k);
    const std::int64_t lat = 150'000 + static_cast<std::int64_t>(rnd() % 301) * 1000;
    buf += format_line(make_frame(t, 0x100, c, 0, c));
    buf += '\n';
    if (k % 10000 != 9999) {
      buf += format_line(make_frame(t + 10'000, 0x101, c, 0, c));
      buf += '\n';
    }
    buf += format_line(make_frame(t + 10'000 + lat, 0x180, c, c, c));
    buf += '\n';
    if (buf.size() > (1 << 20)) {
      std::fwrite(buf.data(), 1, buf.size(), out);
      buf.clear();
    }
  }
  std::fwrite(buf.data(), 1, buf.size(), out);
  return std::fclose(out) == 0 ? 0 : 1;
}
