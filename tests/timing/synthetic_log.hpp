// Synthetic candump logs for the imptrack-timing tests and the performance script: a control
// loop REFERENCE(k), SENSOR(k), COMMAND(k) per cycle, with known timing that the tests then
// perturb (drop, duplicate, reorder) and check figure by figure.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

namespace imptrack::timing::testing {

struct LogFrame {
  std::int64_t ts_ns = 0;
  std::uint32_t id = 0;
  std::array<std::uint8_t, 8> data{};
  std::uint8_t len = 8;
};

struct ControlLogSpec {
  int cycles = 1000;
  std::int64_t t0_ns = 1'797'104'919'000'000'000;
  std::int64_t period_ns = 1'000'000;
  std::int64_t sensor_after_reference_ns = 10'000;
  std::function<std::int64_t(int)> jitter_ns = [](int) {
    return std::int64_t{0};
  };  // cycle start offset
  std::function<std::int64_t(int)> latency_ns = [](int) {
    return std::int64_t{300'000};
  };  // sensor -> command
  std::uint32_t reference_id = 0x100, sensor_id = 0x101, command_id = 0x180;
};

// Alive counter in bits 8..11, command's SensorCounter in bits 12..15 (PROTOCOL-DRAFT.md).
inline LogFrame make_frame(std::int64_t ts, std::uint32_t id, unsigned alive, unsigned echo = 0,
                           unsigned cycle = 0) {
  LogFrame f;
  f.ts_ns = ts;
  f.id = id;
  f.data[1] = static_cast<std::uint8_t>((alive & 0xF) | ((echo & 0xF) << 4));
  f.data[2] = static_cast<std::uint8_t>(cycle & 0xFF);  // cycle number, so tests can find frames
  f.data[3] = static_cast<std::uint8_t>((cycle >> 8) & 0xFF);
  f.data[0] = static_cast<std::uint8_t>(
      0x5A ^ f.data[1] ^ f.data[2] ^
      f.data[3]);  // stand-in for the CRC byte  // stand-in for the CRC byte
  return f;
}

// Frames in log (timestamp) order.
inline std::vector<LogFrame> make_control_log(const ControlLogSpec& s) {
  std::vector<LogFrame> out;
  out.reserve(static_cast<std::size_t>(s.cycles) * 3);
  for (int k = 0; k < s.cycles; ++k) {
    const std::int64_t t = s.t0_ns + k * s.period_ns + s.jitter_ns(k);
    const auto c = static_cast<unsigned>(k);
    out.push_back(make_frame(t, s.reference_id, c, 0, c));
    out.push_back(make_frame(t + s.sensor_after_reference_ns, s.sensor_id, c, 0, c));
    out.push_back(
        make_frame(t + s.sensor_after_reference_ns + s.latency_ns(k), s.command_id, c, c, c));
  }
  // Long latencies put a command after later frames: keep the log in timestamp order, as candump.
  std::stable_sort(out.begin(), out.end(),
                   [](const LogFrame& a, const LogFrame& b) { return a.ts_ns < b.ts_ns; });
  return out;
}

// "(1797104919.519266) vcan0 101#5A0100..."
inline std::string format_line(const LogFrame& f, const char* iface = "vcan0") {
  static const char* hex = "0123456789ABCDEF";
  char buf[96];
  const std::int64_t sec = f.ts_ns / 1'000'000'000;
  const std::int64_t usec = (f.ts_ns % 1'000'000'000) / 1000;
  int n = std::snprintf(buf, sizeof buf, "(%lld.%06lld) %s %03X#", static_cast<long long>(sec),
                        static_cast<long long>(usec), iface, static_cast<unsigned>(f.id));
  std::string s(buf, static_cast<std::size_t>(n));
  for (unsigned i = 0; i < f.len; ++i) {
    s.push_back(hex[f.data[i] >> 4]);
    s.push_back(hex[f.data[i] & 0xF]);
  }
  return s;
}

inline std::string format_log(const std::vector<LogFrame>& frames) {
  std::string s;
  for (const auto& f : frames) s += format_line(f) + "\n";
  return s;
}

// Index of the frame of `id` in cycle k (bytes 2..3 hold the cycle number).
inline std::size_t find_frame(const std::vector<LogFrame>& v, std::uint32_t id, int k) {
  for (std::size_t i = 0; i < v.size(); ++i)
    if (v[i].id == id && (v[i].data[2] | (v[i].data[3] << 8)) == (k & 0xFFFF)) return i;
  return v.size();
}

}  // namespace imptrack::timing::testing
