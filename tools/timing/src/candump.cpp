#include "imptrack/timing/candump.hpp"

#include <cstddef>

namespace imptrack::timing {
namespace {

constexpr std::array<std::uint8_t, 16> kFdLen{0, 1,  2,  3,  4,  5,  6,  7,
                                              8, 12, 16, 20, 24, 32, 48, 64};

int hex_value(char c) noexcept {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

bool is_space(char c) noexcept { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

// A cursor over the line; every access is bounds-checked.
struct Cursor {
  std::string_view s;
  std::size_t i = 0;
  [[nodiscard]] bool done() const { return i >= s.size(); }
  [[nodiscard]] char peek() const { return i < s.size() ? s[i] : '\0'; }
  void skip_space() {
    while (i < s.size() && is_space(s[i])) ++i;
  }
  std::string_view token() {  // up to the next whitespace
    std::size_t b = i;
    while (i < s.size() && !is_space(s[i])) ++i;
    return s.substr(b, i - b);
  }
};

// "(sec.frac)" -> nanoseconds. Up to 9 fractional digits are used, further ones ignored.
bool parse_timestamp(std::string_view t, std::int64_t& ns) noexcept {
  if (t.size() < 3 || t.front() != '(' || t.back() != ')') return false;
  t = t.substr(1, t.size() - 2);
  std::size_t i = 0;
  std::int64_t sec = 0;
  std::size_t int_digits = 0;
  while (i < t.size() && t[i] >= '0' && t[i] <= '9') {
    if (++int_digits > 10) return false;  // > 300 years: not a timestamp
    sec = sec * 10 + (t[i] - '0');
    ++i;
  }
  // Seconds must convert to int64 nanoseconds without overflow (found by fuzz_candump_parser).
  if (int_digits == 0 || sec > 9'000'000'000) return false;
  std::int64_t frac = 0;
  int frac_digits = 0;
  if (i < t.size()) {
    if (t[i] != '.') return false;
    ++i;
    if (i >= t.size()) return false;
    while (i < t.size()) {
      if (t[i] < '0' || t[i] > '9') return false;
      if (frac_digits < 9) {
        frac = frac * 10 + (t[i] - '0');
        ++frac_digits;
      }
      ++i;
    }
  }
  for (int d = frac_digits; d < 9; ++d) frac *= 10;
  ns = sec * 1'000'000'000 + frac;
  return true;
}

bool parse_hex_u32(std::string_view t, std::uint32_t& v) noexcept {
  if (t.empty() || t.size() > 8) return false;
  v = 0;
  for (char c : t) {
    int h = hex_value(c);
    if (h < 0) return false;
    v = (v << 4) | static_cast<std::uint32_t>(h);
  }
  return true;
}

// Identifier field: 3 hex digits = standard, 8 hex digits = extended or error frame.
const char* parse_id(std::string_view t, Frame& f) noexcept {
  std::uint32_t v = 0;
  if (!parse_hex_u32(t, v)) return "identifier is not hexadecimal";
  if (t.size() == 3) {
    if (v > kCanSffMask) return "standard identifier above 0x7FF";
    f.id = v;
    return nullptr;
  }
  if (t.size() == 8) {
    if (v & kCanErrFlag) {
      f.error = true;
      f.id = v & kCanEffMask;
      return nullptr;
    }
    if (v & ~kCanEffMask) return "identifier has flag bits set";
    f.extended = true;
    f.id = v;
    return nullptr;
  }
  return "identifier must have 3 or 8 hex digits";
}

// Hex payload, optionally with '.' separators between bytes, up to `max` bytes.
const char* parse_payload(std::string_view t, Frame& f, std::size_t max) noexcept {
  std::size_t n = 0;
  std::size_t i = 0;
  while (i < t.size()) {
    if (t[i] == '.') {
      ++i;
      continue;
    }
    if (i + 1 >= t.size()) return "odd number of hex digits in payload";
    int hi = hex_value(t[i]);
    int lo = hex_value(t[i + 1]);
    if (hi < 0 || lo < 0) return "payload is not hexadecimal";
    if (n >= max) return "payload too long";
    f.data[n++] = static_cast<std::uint8_t>((hi << 4) | lo);
    i += 2;
  }
  f.len = static_cast<std::uint8_t>(n);
  return nullptr;
}

// "ID#...", "ID##F...", "ID#R[n]" (candump -l / -L)
LineResult parse_log_frame(std::string_view t, Frame& f) noexcept {
  std::size_t hash = t.find('#');
  if (hash == std::string_view::npos) return {LineKind::malformed, "missing '#' in frame field"};
  if (const char* e = parse_id(t.substr(0, hash), f)) return {LineKind::malformed, e};
  std::string_view rest = t.substr(hash + 1);
  if (!rest.empty() && rest.front() == '#') {  // CAN FD
    rest.remove_prefix(1);
    if (!rest.empty() && rest.front() == '#')
      return {LineKind::malformed, "CAN XL frames are not supported"};
    if (rest.empty()) return {LineKind::malformed, "CAN FD frame without flags nibble"};
    int flags = hex_value(rest.front());
    if (flags < 0) return {LineKind::malformed, "CAN FD flags nibble is not hexadecimal"};
    f.fd = true;
    f.fd_flags = static_cast<std::uint8_t>(flags);
    if (const char* e = parse_payload(rest.substr(1), f, 64)) return {LineKind::malformed, e};
    std::uint8_t dlc = fd_len_to_dlc(f.len);
    if (kFdLen[dlc] != f.len)
      return {LineKind::malformed, "CAN FD payload length is not a valid FD length"};
    f.dlc = dlc;
    return {LineKind::frame, ""};
  }
  if (!rest.empty() && (rest.front() == 'R' || rest.front() == 'r')) {  // remote request
    f.remote = true;
    f.len = 0;
    f.dlc = 0;
    rest.remove_prefix(1);
    if (!rest.empty()) {
      int d = hex_value(rest.front());
      if (d < 0 || d > 8) return {LineKind::malformed, "remote frame DLC must be 0..8"};
      f.len = static_cast<std::uint8_t>(d);
      f.dlc = f.len;
      rest.remove_prefix(1);
      if (!rest.empty() && rest.front() == '_' && rest.size() == 2) {
        int raw = hex_value(rest[1]);
        if (raw < 9 || f.len != 8) return {LineKind::malformed, "bad len8_dlc suffix"};
        f.dlc = static_cast<std::uint8_t>(raw);
        rest = {};
      }
      if (!rest.empty()) return {LineKind::malformed, "trailing characters after remote frame"};
    }
    return {LineKind::frame, ""};
  }
  std::string_view payload = rest;
  std::string_view suffix;
  if (std::size_t u = rest.find('_'); u != std::string_view::npos) {
    payload = rest.substr(0, u);
    suffix = rest.substr(u + 1);
  }
  if (const char* e = parse_payload(payload, f, 8)) return {LineKind::malformed, e};
  f.dlc = f.len;
  if (!suffix.empty() || rest.find('_') != std::string_view::npos) {
    int raw = suffix.size() == 1 ? hex_value(suffix[0]) : -1;
    if (raw < 9 || f.len != 8) return {LineKind::malformed, "bad len8_dlc suffix"};
    f.dlc = static_cast<std::uint8_t>(raw);
  }
  return {LineKind::frame, ""};
}

// "ID  [n]  AA BB ..." or "ID  [nn]  ..." (candump console format, -ta and friends)
LineResult parse_console_frame(Cursor& c, std::string_view id_tok, Frame& f) noexcept {
  if (const char* e = parse_id(id_tok, f)) return {LineKind::malformed, e};
  c.skip_space();
  std::string_view len_tok = c.token();
  if (len_tok.size() < 3 || len_tok.front() != '[' || len_tok.back() != ']')
    return {LineKind::malformed, "expected '[len]' after identifier"};
  std::string_view digits = len_tok.substr(1, len_tok.size() - 2);
  unsigned len = 0;
  for (char ch : digits) {
    if (ch < '0' || ch > '9' || digits.size() > 2)
      return {LineKind::malformed, "bad '[len]' field"};
    len = len * 10 + static_cast<unsigned>(ch - '0');
  }
  // candump prints "[%d]" for classic frames and "[%02d]" for CAN FD frames.
  f.fd = digits.size() == 2;
  if (f.fd) {
    std::uint8_t dlc = fd_len_to_dlc(static_cast<std::uint8_t>(len > 64 ? 64 : len));
    if (len > 64 || kFdLen[dlc] != len)
      return {LineKind::malformed, "CAN FD length is not a valid FD length"};
    f.dlc = dlc;
  } else if (len > 8) {
    return {LineKind::malformed, "classic length above 8"};
  }
  c.skip_space();
  if (c.s.substr(c.i).starts_with("remote request")) {
    f.remote = true;
    f.len = static_cast<std::uint8_t>(len);
    f.dlc = f.len;
    return {LineKind::frame, ""};
  }
  std::size_t n = 0;
  while (n < len) {
    c.skip_space();
    std::string_view b = c.token();
    if (b.size() != 2) return {LineKind::malformed, "payload shorter than '[len]'"};
    int hi = hex_value(b[0]);
    int lo = hex_value(b[1]);
    if (hi < 0 || lo < 0) return {LineKind::malformed, "payload is not hexadecimal"};
    f.data[n++] = static_cast<std::uint8_t>((hi << 4) | lo);
  }
  f.len = static_cast<std::uint8_t>(len);
  if (!f.fd) f.dlc = f.len;
  // Anything after the payload (ASCII dump with -a, "ERRORFRAME" text with -e) is ignored.
  return {LineKind::frame, ""};
}

}  // namespace

std::uint8_t fd_dlc_to_len(std::uint8_t dlc) noexcept { return kFdLen[dlc & 0x0F]; }

std::uint8_t fd_len_to_dlc(std::uint8_t len) noexcept {
  for (std::uint8_t d = 0; d < 16; ++d)
    if (kFdLen[d] >= len) return d;
  return 15;
}

LineResult parse_candump_line(std::string_view line, Frame& out) noexcept {
  out = Frame{};
  Cursor c{line};
  c.skip_space();
  if (c.done()) return {LineKind::blank, ""};
  std::string_view ts = c.token();
  if (!parse_timestamp(ts, out.timestamp_ns))
    return {LineKind::malformed, "bad or missing '(seconds.fraction)' timestamp"};
  c.skip_space();
  out.interface = c.token();
  if (out.interface.empty()) return {LineKind::malformed, "missing interface name"};
  c.skip_space();
  std::string_view frame_tok = c.token();
  if (frame_tok.empty()) return {LineKind::malformed, "missing frame"};
  LineResult r;
  if (frame_tok.find('#') != std::string_view::npos) {
    r = parse_log_frame(frame_tok, out);
    if (r.kind != LineKind::frame) return r;
    c.skip_space();
    std::string_view extra = c.token();  // optional single direction flag (R/T)
    c.skip_space();
    if (!c.done() || extra.size() > 1)
      return {LineKind::malformed, "trailing characters after frame"};
  } else {
    r = parse_console_frame(c, frame_tok, out);
    if (r.kind != LineKind::frame) return r;
  }
  if (out.error) {  // error frames carry the error class in the ID and 8 data bytes
    out.fd = false;
    out.remote = false;
  }
  return r;
}

}  // namespace imptrack::timing
