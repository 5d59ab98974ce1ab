#include "imptrack/timing/dbc_attributes.hpp"

#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace imptrack::timing {
namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }
bool is_ident_start(char c) { return std::isalpha(static_cast<unsigned char>(c)) || c == '_'; }
bool is_ident(char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; }

struct Token {
  enum Kind { end, ident, number, string, comma, semicolon, other } kind = end;
  std::string_view text;  // ident / other
  std::string str;        // string contents
  double num = 0.0;
};

// Tokens of one statement (the text from its keyword to its ';').
struct Scanner {
  std::string_view s;
  std::size_t i = 0;
  Token next() {
    Token t;
    while (i < s.size() && is_space(s[i])) ++i;
    if (i >= s.size()) return t;
    const char c = s[i];
    if (is_ident_start(c)) {
      const std::size_t b = i;
      while (i < s.size() && is_ident(s[i])) ++i;
      t.kind = Token::ident;
      t.text = s.substr(b, i - b);
      return t;
    }
    if (c == '"') {
      ++i;
      t.kind = Token::string;
      while (i < s.size() && s[i] != '"') {
        if (s[i] == '\\' && i + 1 < s.size()) ++i;
        t.str.push_back(s[i++]);
      }
      if (i >= s.size()) {
        t.kind = Token::other;  // unterminated string
        t.text = "\"";
        return t;
      }
      ++i;
      return t;
    }
    if (c == ',' || c == ';') {
      ++i;
      t.kind = c == ',' ? Token::comma : Token::semicolon;
      return t;
    }
    if (c == '-' || c == '+' || c == '.' || std::isdigit(static_cast<unsigned char>(c))) {
      std::size_t b = i + (c == '+' ? 1 : 0);
      double v = 0.0;
      auto [p, ec] = std::from_chars(s.data() + b, s.data() + s.size(), v);
      if (ec == std::errc{} && std::isfinite(v)) {
        i = static_cast<std::size_t>(p - s.data());
        t.kind = Token::number;
        t.num = v;
        return t;
      }
    }
    t.kind = Token::other;
    t.text = s.substr(i, 1);
    ++i;
    return t;
  }
};

std::optional<AttrObject> object_of(std::string_view kw) {
  if (kw == "BU_") return AttrObject::node;
  if (kw == "BO_") return AttrObject::message;
  if (kw == "SG_") return AttrObject::signal;
  if (kw == "EV_") return AttrObject::env;
  return std::nullopt;
}

// Checks `v` against the definition and fills in the enum's other half. Empty string = valid.
std::string resolve(const AttributeDef& d, AttrValue& v) {
  switch (d.type) {
    case AttrType::enumeration: {
      if (v.is_text) {
        for (std::size_t k = 0; k < d.enum_values.size(); ++k)
          if (d.enum_values[k] == v.text) {
            v.number = static_cast<double>(k);
            return {};
          }
        return "value \"" + v.text + "\" is not one of the ENUM values of " + d.name;
      }
      const double n = v.number;
      if (n != std::floor(n) || n < 0 || n >= static_cast<double>(d.enum_values.size()))
        return "ENUM index " + std::to_string(n) + " out of range for " + d.name + " (" +
               std::to_string(d.enum_values.size()) + " values)";
      v.text = d.enum_values[static_cast<std::size_t>(n)];
      return {};
    }
    case AttrType::string:
      if (!v.is_text) return "STRING attribute " + d.name + " given a number";
      return {};
    case AttrType::integer:
    case AttrType::hex:
    case AttrType::floating: {
      if (v.is_text) return "numeric attribute " + d.name + " given a string";
      if (d.type != AttrType::floating && v.number != std::floor(v.number))
        return "INT attribute " + d.name + " given a non-integer value";
      const bool bounded = !(d.min == 0.0 && d.max == 0.0);
      if (bounded && (v.number < d.min || v.number > d.max)) {
        std::ostringstream os;
        os << d.name << " = " << v.number << " outside its range " << d.min << ".." << d.max;
        return os.str();
      }
      return {};
    }
  }
  return {};
}

// Reads a value token (number or string) into `v`.
bool read_value(const Token& t, AttrValue& v) {
  if (t.kind == Token::number) {
    v.is_text = false;
    v.number = t.num;
    return true;
  }
  if (t.kind == Token::string) {
    v.is_text = true;
    v.text = t.str;
    return true;
  }
  return false;
}

struct Parser {
  DbcAttributes& out;
  std::size_t line;
  void error(std::string why) { out.errors.push_back({line, std::move(why)}); }

  void ba_def(Scanner sc) {
    AttributeDef d;
    Token t = sc.next();
    if (t.kind == Token::ident) {
      auto o = object_of(t.text);
      if (!o) return error("BA_DEF_: unknown object type '" + std::string(t.text) + "'");
      d.object = *o;
      t = sc.next();
    }
    if (t.kind != Token::string || t.str.empty())
      return error("BA_DEF_: missing \"attribute name\"");
    d.name = t.str;
    t = sc.next();
    if (t.kind != Token::ident) return error("BA_DEF_ " + d.name + ": missing value type");
    if (t.text == "INT" || t.text == "HEX" || t.text == "FLOAT") {
      d.type = t.text == "INT"   ? AttrType::integer
               : t.text == "HEX" ? AttrType::hex
                                 : AttrType::floating;
      const Token a = sc.next(), b = sc.next();
      if (a.kind != Token::number || b.kind != Token::number)
        return error("BA_DEF_ " + d.name + ": bad min/max");
      d.min = a.num;
      d.max = b.num;
      if (d.min > d.max) return error("BA_DEF_ " + d.name + ": min above max");
    } else if (t.text == "STRING") {
      d.type = AttrType::string;
    } else if (t.text == "ENUM") {
      d.type = AttrType::enumeration;
      for (;;) {
        const Token e = sc.next();
        if (e.kind != Token::string) return error("BA_DEF_ " + d.name + ": bad ENUM value list");
        d.enum_values.push_back(e.str);
        Scanner probe = sc;
        const Token n = probe.next();
        if (n.kind == Token::comma) {
          sc = probe;
          continue;
        }
        break;
      }
    } else {
      return error("BA_DEF_ " + d.name + ": unknown value type '" + std::string(t.text) + "'");
    }
    if (sc.next().kind != Token::semicolon) return error("BA_DEF_ " + d.name + ": missing ';'");
    if (out.defs.count(d.name))
      return error("BA_DEF_ " + d.name + ": defined twice (the first is kept)");
    out.defs.emplace(d.name, std::move(d));
  }

  void ba_def_def(Scanner sc) {
    const Token n = sc.next();
    if (n.kind != Token::string) return error("BA_DEF_DEF_: missing \"attribute name\"");
    AttrValue v;
    if (!read_value(sc.next(), v)) return error("BA_DEF_DEF_ " + n.str + ": missing value");
    if (sc.next().kind != Token::semicolon) return error("BA_DEF_DEF_ " + n.str + ": missing ';'");
    auto it = out.defs.find(n.str);
    if (it == out.defs.end())
      return error("BA_DEF_DEF_ " + n.str + ": attribute not defined by a BA_DEF_");
    if (auto why = resolve(it->second, v); !why.empty()) return error("BA_DEF_DEF_: " + why);
    it->second.default_value = v;
  }

  void ba(Scanner sc) {
    const Token n = sc.next();
    if (n.kind != Token::string) return error("BA_: missing \"attribute name\"");
    Token t = sc.next();
    AttrObject obj = AttrObject::network;
    std::uint32_t msg_id = 0;
    if (t.kind == Token::ident) {
      auto o = object_of(t.text);
      if (!o) return error("BA_ " + n.str + ": unknown object type '" + std::string(t.text) + "'");
      obj = *o;
      if (obj == AttrObject::message || obj == AttrObject::signal) {
        const Token id = sc.next();
        if (id.kind != Token::number || id.num < 0 || id.num > 4294967295.0 ||
            id.num != std::floor(id.num))
          return error("BA_ " + n.str + ": bad message identifier");
        msg_id = static_cast<std::uint32_t>(id.num);
        if (obj == AttrObject::signal && sc.next().kind != Token::ident)
          return error("BA_ " + n.str + ": missing signal name");
      } else if (sc.next().kind != Token::ident) {
        return error("BA_ " + n.str + ": missing object name");
      }
      t = sc.next();
    }
    AttrValue v;
    if (!read_value(t, v)) return error("BA_ " + n.str + ": missing value");
    if (sc.next().kind != Token::semicolon) return error("BA_ " + n.str + ": missing ';'");
    auto it = out.defs.find(n.str);
    if (it != out.defs.end()) {
      if (it->second.object != obj)
        return error("BA_ " + n.str + ": assigned to another object type than its BA_DEF_");
      if (auto why = resolve(it->second, v); !why.empty()) return error("BA_: " + why);
    } else {
      error("BA_ " + n.str + ": attribute not defined by a BA_DEF_ (value used as written)");
    }
    if (obj == AttrObject::message) out.message[{n.str, msg_id}] = v;
  }
};

}  // namespace

std::optional<AttrValue> DbcAttributes::message_value(std::string_view name,
                                                      std::uint32_t key) const {
  if (auto it = message.find({std::string(name), key}); it != message.end()) return it->second;
  if (auto d = defs.find(std::string(name));
      d != defs.end() && d->second.object == AttrObject::message)
    return d->second.default_value;
  return std::nullopt;
}

bool DbcAttributes::message_assigned(std::string_view name, std::uint32_t key) const {
  return message.count({std::string(name), key}) != 0;
}

DbcAttributes parse_dbc_attributes(std::string_view text) {
  DbcAttributes out;
  std::size_t pos = 0, lineno = 0;
  // Statements terminated by ';' that may span lines: skipped (or, for BA_*, collected) to the
  // ';' outside quotes, as parse_dbc does.
  static constexpr std::string_view kTerminated[] = {
      "CM_",          "VAL_",       "VAL_TABLE_", "BA_DEF_REL_", "BA_REL_",      "BA_DEF_DEF_REL_",
      "SIG_VALTYPE_", "SIG_GROUP_", "BO_TX_BU_",  "EV_",         "ENVVAR_DATA_", "SIG_TYPE_REF_",
      "SG_MUL_VAL_",  "CAT_",       "CAT_DEF_",   "FILTER"};
  while (pos < text.size()) {
    std::size_t nl = text.find('\n', pos);
    std::string_view line =
        text.substr(pos, nl == std::string_view::npos ? std::string_view::npos : nl - pos);
    const std::size_t line_start = pos;
    pos = nl == std::string_view::npos ? text.size() : nl + 1;
    ++lineno;
    std::size_t i = 0;
    while (i < line.size() && is_space(line[i])) ++i;
    std::size_t b = i;
    while (i < line.size() && is_ident(line[i])) ++i;
    const std::string_view kw = line.substr(b, i - b);
    const bool wanted = kw == "BA_DEF_" || kw == "BA_DEF_DEF_" || kw == "BA_";
    bool terminated = wanted;
    for (auto t : kTerminated) terminated = terminated || kw == t;
    if (!terminated) continue;
    // Find the ';' outside quotes from the keyword on, across lines.
    const std::size_t stmt_start = line_start + i;
    std::size_t j = stmt_start;
    bool quote = false;
    const std::size_t first_line = lineno;
    for (; j < text.size(); ++j) {
      const char c = text[j];
      if (c == '"') quote = !quote;
      else if (c == '\\' && quote && j + 1 < text.size()) ++j;
      else if (c == ';' && !quote) break;
    }
    if (j >= text.size()) {
      if (wanted) out.errors.push_back({first_line, std::string(kw) + ": missing ';'"});
      break;
    }
    // Lines consumed: continue after the line holding the ';'.
    for (std::size_t k = stmt_start; k < j; ++k) lineno += text[k] == '\n' ? 1 : 0;
    std::size_t after = text.find('\n', j);
    pos = after == std::string_view::npos ? text.size() : after + 1;
    if (!wanted) continue;
    Parser p{out, first_line};
    Scanner sc{text.substr(stmt_start, j + 1 - stmt_start)};
    if (kw == "BA_DEF_") p.ba_def(sc);
    else if (kw == "BA_DEF_DEF_") p.ba_def_def(sc);
    else p.ba(sc);
  }
  return out;
}

DbcAttributes load_dbc_attributes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open DBC file '" + path + "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_dbc_attributes(ss.str());
}

}  // namespace imptrack::timing
