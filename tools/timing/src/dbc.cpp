#include "imptrack/timing/dbc.hpp"

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace imptrack::timing {
namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

struct Lexer {
  std::string_view s;
  std::size_t i = 0;
  void ws() {
    while (i < s.size() && is_space(s[i])) ++i;
  }
  bool eat(char c) {
    ws();
    if (i < s.size() && s[i] == c) {
      ++i;
      return true;
    }
    return false;
  }
  std::string_view ident() {  // C identifier
    ws();
    std::size_t b = i;
    while (i < s.size() && (std::isalnum(static_cast<unsigned char>(s[i])) || s[i] == '_')) ++i;
    return s.substr(b, i - b);
  }
  bool uint(std::uint64_t& v) {
    ws();
    auto [p, ec] = std::from_chars(s.data() + i, s.data() + s.size(), v);
    if (ec != std::errc{}) return false;
    i = static_cast<std::size_t>(p - s.data());
    return true;
  }
  bool number(double& v) {
    ws();
    // from_chars for double: accepts e.g. "1e-07", "-0.5", "1E+3"; does not accept a leading '+'.
    std::size_t b = i;
    if (b < s.size() && s[b] == '+') ++b;
    auto [p, ec] = std::from_chars(s.data() + b, s.data() + s.size(), v);
    if (ec != std::errc{} || !std::isfinite(v)) return false;
    i = static_cast<std::size_t>(p - s.data());
    return true;
  }
  bool quoted(std::string& out) {
    ws();
    if (i >= s.size() || s[i] != '"') return false;
    ++i;
    out.clear();
    while (i < s.size() && s[i] != '"') {
      if (s[i] == '\\' && i + 1 < s.size()) ++i;
      out.push_back(s[i++]);
    }
    if (i >= s.size()) return false;
    ++i;
    return true;
  }
  [[nodiscard]] bool at_end() {
    ws();
    return i >= s.size();
  }
};

std::optional<Signal> fail_sg(std::string* error, const char* why) {
  if (error) *error = why;
  return std::nullopt;
}

// Statement keywords of the DBC format (Vector's DBC file format documentation); a line starting
// with anything else is not DBC.
bool is_dbc_keyword(std::string_view kw) {
  static constexpr std::string_view kKeywords[] = {"VERSION",
                                                   "NS_",
                                                   "BS_",
                                                   "BU_",
                                                   "BO_",
                                                   "SG_",
                                                   "CM_",
                                                   "VAL_",
                                                   "VAL_TABLE_",
                                                   "BA_",
                                                   "BA_DEF_",
                                                   "BA_DEF_DEF_",
                                                   "BA_DEF_REL_",
                                                   "BA_REL_",
                                                   "BA_DEF_DEF_REL_",
                                                   "BA_DEF_SGTYPE_",
                                                   "BA_SGTYPE_",
                                                   "SIG_VALTYPE_",
                                                   "SIG_GROUP_",
                                                   "BO_TX_BU_",
                                                   "EV_",
                                                   "ENVVAR_DATA_",
                                                   "SIG_TYPE_REF_",
                                                   "SG_MUL_VAL_",
                                                   "CAT_",
                                                   "CAT_DEF_",
                                                   "FILTER",
                                                   "SGTYPE_",
                                                   "SGTYPE_VAL_",
                                                   "SIG_GROUP_",
                                                   "SIGTYPE_VALTYPE_",
                                                   "NS_DESC_",
                                                   "BU_SG_REL_",
                                                   "BU_EV_REL_",
                                                   "BU_BO_REL_"};
  for (auto k : kKeywords)
    if (kw == k) return true;
  return false;
}

// Next bit position when walking a Motorola signal from MSB to LSB (DBC sawtooth numbering).
unsigned motorola_next(unsigned pos) { return (pos % 8 == 0) ? pos + 15 : pos - 1; }

}  // namespace

std::uint64_t Signal::raw_unsigned(std::span<const std::uint8_t> data) const noexcept {
  std::uint64_t v = 0;
  const std::size_t nbits = data.size() * 8;
  auto bit = [&](unsigned pos) -> std::uint64_t {
    if (pos >= nbits) return 0;
    return (data[pos / 8] >> (pos % 8)) & 1u;
  };
  if (order == ByteOrder::intel) {
    for (unsigned k = 0; k < length && k < 64; ++k) v |= bit(start_bit + k) << k;
  } else {
    unsigned pos = start_bit;
    for (unsigned k = 0; k < length && k < 64; ++k) {
      v = (v << 1) | bit(pos);
      pos = motorola_next(pos);
    }
  }
  return v;
}

std::int64_t Signal::raw(std::span<const std::uint8_t> data) const noexcept {
  std::uint64_t u = raw_unsigned(data);
  if (is_signed && length > 0 && length < 64 && ((u >> (length - 1)) & 1u))
    u |= ~std::uint64_t{0} << length;
  return static_cast<std::int64_t>(u);
}

double Signal::physical(std::span<const std::uint8_t> data) const noexcept {
  double r = is_signed ? static_cast<double>(raw(data)) : static_cast<double>(raw_unsigned(data));
  return r * factor + offset;
}

bool Signal::fits(std::size_t len) const noexcept {
  const std::size_t nbits = len * 8;
  if (order == ByteOrder::intel) return start_bit + length <= nbits;
  unsigned pos = start_bit;
  for (unsigned k = 0; k < length; ++k) {
    if (pos >= nbits) return false;
    if (k + 1 < length) pos = motorola_next(pos);
  }
  return true;
}

bool Signal::integral_scaling() const noexcept {
  return std::floor(factor) == factor && std::floor(offset) == offset;
}

const Signal* Message::find_signal(std::string_view n) const noexcept {
  for (const auto& s : signals)
    if (s.name == n) return &s;
  return nullptr;
}

const Message* Dbc::find(std::uint32_t key) const noexcept {
  for (const auto& m : messages)
    if (m.key() == key) return &m;
  return nullptr;
}

const Message* Dbc::find_by_name(std::string_view n) const noexcept {
  for (const auto& m : messages)
    if (m.name == n) return &m;
  return nullptr;
}

// BO_ <id> <name>: <dlc> <sender>
std::optional<Message> parse_bo_line(std::string_view line, std::string* error) {
  auto fail = [&](const char* why) -> std::optional<Message> {
    if (error) *error = why;
    return std::nullopt;
  };
  Lexer lx{line};
  if (lx.ident() != "BO_") return fail("not a BO_ line");
  std::uint64_t id = 0;
  if (!lx.uint(id) || id > 0xFFFFFFFFull) return fail("BO_: bad message identifier");
  Message m;
  m.extended = (id & 0x80000000ull) != 0;
  m.id = static_cast<std::uint32_t>(id & 0x1FFFFFFFull);
  if (!m.extended && m.id > 0x7FF) return fail("BO_: standard identifier above 0x7FF");
  m.name = std::string(lx.ident());
  if (m.name.empty()) return fail("BO_: missing message name");
  if (!lx.eat(':')) return fail("BO_: missing ':' after the name");
  std::uint64_t dlc = 0;
  if (!lx.uint(dlc) || dlc > 64) return fail("BO_: bad DLC");
  m.dlc = static_cast<unsigned>(dlc);
  m.sender = std::string(lx.ident());
  if (!lx.at_end()) return fail("BO_: trailing characters");
  return m;
}

// SG_ <name> [M|m<n>] : <start>|<len>@<order><sign> (<factor>,<offset>) [<min>|<max>] "<unit>"
// <rx,...>
std::optional<Signal> parse_sg_line(std::string_view line, std::string* error) {
  Lexer lx{line};
  if (lx.ident() != "SG_") return fail_sg(error, "not a SG_ line");
  Signal s;
  s.name = std::string(lx.ident());
  if (s.name.empty()) return fail_sg(error, "SG_: missing signal name");
  lx.ws();
  if (lx.i < line.size() && line[lx.i] != ':') {
    std::string_view mux = lx.ident();
    if (mux == "M") {
      s.is_multiplexer = true;
    } else if (mux.size() >= 2 && mux[0] == 'm') {
      std::string_view digits = mux.substr(1);
      if (digits.back() == 'M') {  // extended multiplexing "m3M": multiplexed and multiplexer
        s.is_multiplexer = true;
        digits.remove_suffix(1);
      }
      std::uint64_t v = 0;
      auto [p, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v);
      if (ec != std::errc{} || p != digits.data() + digits.size())
        return fail_sg(error, "SG_: bad multiplex indicator");
      s.mux_id = v;
    } else {
      return fail_sg(error, "SG_: bad multiplex indicator");
    }
  }
  if (!lx.eat(':')) return fail_sg(error, "SG_: missing ':'");
  std::uint64_t start = 0, len = 0;
  if (!lx.uint(start) || start > 511) return fail_sg(error, "SG_: bad start bit");
  if (!lx.eat('|')) return fail_sg(error, "SG_: missing '|' between start bit and length");
  if (!lx.uint(len) || len == 0 || len > 64) return fail_sg(error, "SG_: bad length (1..64)");
  s.start_bit = static_cast<unsigned>(start);
  s.length = static_cast<unsigned>(len);
  if (!lx.eat('@')) return fail_sg(error, "SG_: missing '@'");
  if (lx.i >= line.size()) return fail_sg(error, "SG_: missing byte order");
  char order = line[lx.i++];
  if (order == '1') s.order = ByteOrder::intel;
  else if (order == '0') s.order = ByteOrder::motorola;
  else return fail_sg(error, "SG_: byte order must be 0 or 1");
  if (lx.i >= line.size()) return fail_sg(error, "SG_: missing sign");
  char sign = line[lx.i++];
  if (sign == '+') s.is_signed = false;
  else if (sign == '-') s.is_signed = true;
  else return fail_sg(error, "SG_: sign must be + or -");
  if (!lx.eat('(') || !lx.number(s.factor) || !lx.eat(',') || !lx.number(s.offset) || !lx.eat(')'))
    return fail_sg(error, "SG_: bad (factor,offset)");
  if (!lx.eat('[') || !lx.number(s.minimum) || !lx.eat('|') || !lx.number(s.maximum) ||
      !lx.eat(']'))
    return fail_sg(error, "SG_: bad [min|max]");
  if (!lx.quoted(s.unit)) return fail_sg(error, "SG_: bad \"unit\"");
  while (!lx.at_end()) {
    std::string_view rx = lx.ident();
    if (rx.empty()) return fail_sg(error, "SG_: bad receiver list");
    s.receivers.emplace_back(rx);
    lx.eat(',');
  }
  // Motorola signals must be walkable inside 64 bytes; Intel ones must end inside 64 bytes.
  if (s.order == ByteOrder::intel && s.start_bit + s.length > 512)
    return fail_sg(error, "SG_: signal beyond 64 bytes");
  return s;
}

Dbc parse_dbc(std::string_view text) {
  Dbc db;
  std::size_t pos = 0;
  std::size_t lineno = 0;
  constexpr std::size_t kNone = static_cast<std::size_t>(-1);
  std::size_t current = kNone;  // index: push_back would invalidate a pointer
  // A skipped statement may span lines (CM_ "..." strings with newlines): we skip until the
  // terminating ';' outside quotes.
  bool in_skip = false;
  std::size_t skip_from = 0;  // line of the statement being skipped
  bool in_quote = false;
  bool in_ns = false;
  auto scan_skip = [&](std::string_view l) {
    for (char c : l) {
      if (c == '"') in_quote = !in_quote;
      else if (c == ';' && !in_quote) in_skip = false;
    }
  };
  while (pos <= text.size()) {
    std::size_t nl = text.find('\n', pos);
    std::string_view line =
        text.substr(pos, nl == std::string_view::npos ? std::string_view::npos : nl - pos);
    pos = nl == std::string_view::npos ? text.size() + 1 : nl + 1;
    ++lineno;
    if (in_skip) {
      scan_skip(line);
      continue;
    }
    Lexer lx{line};
    lx.ws();
    if (lx.i >= line.size()) continue;
    const bool indented = lx.i > 0;
    std::string_view kw = lx.ident();
    if (in_ns) {  // "NS_ :" is followed by indented lines naming one keyword each
      if (indented && !kw.empty() && lx.at_end()) continue;
      in_ns = false;
    }
    if (kw == "NS_") {
      in_ns = true;
      ++db.skipped["NS_"];
      current = kNone;
      continue;
    }
    if (kw == "BO_") {
      std::string err;
      current = kNone;
      if (auto m = parse_bo_line(line, &err)) {
        if (db.find(m->key()))
          db.errors.push_back({lineno, "BO_ " + m->name + ": identifier already defined by BO_ " +
                                           db.find(m->key())->name});
        db.messages.push_back(std::move(*m));
        current = db.messages.size() - 1;
      } else {
        db.errors.push_back({lineno, err});
      }
    } else if (kw == "SG_") {
      std::string err;
      if (current == kNone) {
        db.errors.push_back({lineno, "SG_ outside a BO_ block"});
      } else if (auto s = parse_sg_line(line, &err)) {
        Message& m = db.messages[current];
        // A signal the message cannot hold would silently decode as zeros: reject it.
        if (!s->fits(m.dlc))
          db.errors.push_back({lineno, "SG_ " + s->name + ": bits beyond the " +
                                           std::to_string(m.dlc) + " bytes of BO_ " + m.name});
        else if (m.find_signal(s->name))
          db.errors.push_back({lineno, "SG_ " + s->name + ": defined twice in BO_ " + m.name});
        m.signals.push_back(std::move(*s));
      } else {
        db.errors.push_back({lineno, err});
      }
    } else {
      if (kw.empty()) kw = "(other)";
      if (!is_dbc_keyword(kw))
        db.errors.push_back({lineno, kw == "(other)"
                                         ? std::string("not a DBC statement")
                                         : "unknown statement '" + std::string(kw) + "'"});
      ++db.skipped[std::string(kw)];
      current = kNone;
      // Statements that end with ';' (VAL_, CM_, BA_, ...) may continue on following lines.
      static constexpr std::string_view kTerminated[] = {
          "CM_",          "VAL_",         "VAL_TABLE_",
          "BA_",          "BA_DEF_",      "BA_DEF_DEF_",
          "BA_DEF_REL_",  "BA_REL_",      "BA_DEF_DEF_REL_",
          "SIG_VALTYPE_", "SIG_GROUP_",   "BO_TX_BU_",
          "EV_",          "ENVVAR_DATA_", "SIG_TYPE_REF_",
          "SG_MUL_VAL_",  "CAT_",         "CAT_DEF_",
          "FILTER"};
      for (auto t : kTerminated)
        if (kw == t) {
          in_skip = true;
          skip_from = lineno;
          in_quote = false;
          scan_skip(line.substr(lx.i));
          break;
        }
    }
  }
  if (in_skip)
    db.errors.push_back({skip_from, "statement not terminated by ';' before the end of the file"});
  return db;
}

Dbc load_dbc(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open DBC file '" + path + "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_dbc(ss.str());
}

}  // namespace imptrack::timing
