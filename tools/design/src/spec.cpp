#include "spec.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <string_view>
#include <type_traits>

#include <nlohmann/json.hpp>
#include <toml++/toml.h>

namespace imptrack::design {

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string fmt_g(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

// Total degree of a polynomial (0 for constants and zero).
int degree(const MPoly& p) {
  int d = 0;
  for (const auto& [e, c] : p.terms()) {
    int k = 0;
    for (int x : e) k += x;
    d = std::max(d, k);
  }
  return d;
}

// Edit distance (insertions, deletions, substitutions, adjacent transpositions) for "did you mean".
std::size_t edit_distance(const std::string& a, const std::string& b) {
  const std::size_t n = a.size(), m = b.size();
  std::vector<std::vector<std::size_t>> d(n + 1, std::vector<std::size_t>(m + 1));
  for (std::size_t i = 0; i <= n; ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= m; ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= n; ++i) {
    for (std::size_t j = 1; j <= m; ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  }
  return d[n][m];
}

// Text from the input as it appears in a message: printable characters only (anything else
// becomes '?') and shortened to `max` characters, so an error stays one readable line.
std::string printable(const std::string& text, std::size_t max) {
  std::string s = text.size() <= max ? text : text.substr(0, max - 3) + "...";
  for (char& ch : s) {
    if (!std::isprint(static_cast<unsigned char>(ch))) ch = '?';
  }
  return s;
}

// A key or mode name from the input as part of a field name: an empty key shows as "" so that a
// field is never empty.
std::string shown_key(const std::string& key) { return key.empty() ? "\"\"" : printable(key, 64); }

// " (did you mean 'x'?)" for the closest candidate within a third of the word's length (at
// least 1, at most 3 edits), else "".
template <typename Names>
std::string suggestion(const std::string& word, const Names& candidates) {
  if (word.size() > 64) return "";
  const std::size_t limit = std::clamp<std::size_t>(word.size() / 3, 1, 3);
  std::string best;
  std::size_t best_d = limit + 1;
  for (const auto& c : candidates) {
    std::string name;
    if constexpr (std::is_convertible_v<decltype(c), std::string>) name = c;
    else name = c.first;
    const std::size_t dd = edit_distance(word, name);
    if (dd < best_d) {
      best_d = dd;
      best = name;
    }
  }
  return best.empty() ? "" : " (did you mean '" + best + "'?)";
}

// ---- expression parser: numbers, names, + - * / ^int, parentheses, unary minus ----------------
// Bounded so that no input can exhaust the stack or the memory: parentheses nest at most
// kMaxNesting deep (the only recursion), a run of signs is read in a loop, an exponent is at
// most 16, and no intermediate polynomial exceeds total degree kMaxEntryDegree (checked before
// a product is formed, so the term count stays small whatever the expression).
class ExprParser {
 public:
  ExprParser(std::string text, std::string field, const std::map<std::string, MPoly>& names,
             std::size_t nvars, std::set<std::string>* used = nullptr)
      : s_(std::move(text)), field_(std::move(field)), names_(names), nvars_(nvars), used_(used) {}

  MPoly parse() {
    MPoly v = sum();
    skip();
    if (pos_ != s_.size()) fail("unexpected '" + std::string(1, s_[pos_]) + "'");
    return v;
  }

 private:
  [[noreturn]] void fail(const std::string& m) const {
    // The expression is quoted (shortened when long) and the column given, so a message stays
    // one readable line whatever the input.
    throw SpecError(field_, "in expression \"" + printable(s_, 80) + "\" at column " +
                                std::to_string(pos_ + 1) + ": " + m);
  }
  void skip() {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
  }
  bool eat(char c) {
    skip();
    if (pos_ < s_.size() && s_[pos_] == c) {
      ++pos_;
      return true;
    }
    return false;
  }
  MPoly times(const MPoly& a, const MPoly& b) const {
    if (degree(a) + degree(b) > kMaxEntryDegree) {
      fail("polynomial degree above " + std::to_string(kMaxEntryDegree) +
           " (the tool's limit for an entry)");
    }
    return a * b;
  }
  MPoly sum() {
    MPoly v = product();
    for (;;) {
      if (eat('+')) v = v + product();
      else if (eat('-')) v = v - product();
      else return v;
    }
  }
  MPoly product() {
    MPoly v = unary();
    for (;;) {
      if (eat('*')) {
        v = times(v, unary());
      } else if (eat('/')) {
        MPoly den = unary();
        if (!den.is_constant()) fail("division by an expression that depends on a parameter");
        Interval c = den.constant_term();
        if (boost::numeric::zero_in(c)) fail("division by zero");
        v = v.scaled(Interval(1.0) / c);
      } else {
        return v;
      }
    }
  }
  MPoly unary() {
    bool negative = false;
    for (;;) {  // a loop, not recursion: "- - - ... x" of any length costs no stack
      if (eat('-')) negative = !negative;
      else if (eat('+')) continue;
      else break;
    }
    MPoly v = power();
    return negative ? -v : v;
  }
  MPoly power() {
    MPoly base = atom();
    if (eat('^')) {
      skip();
      std::size_t start = pos_;
      int k = 0;
      while (pos_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[pos_]))) {
        if (k <= 16) k = 10 * k + (s_[pos_] - '0');
        ++pos_;
      }
      if (start == pos_) fail("exponent must be a non-negative integer literal");
      if (k > 16) fail("exponent above 16");
      if (degree(base) * k > kMaxEntryDegree) {
        fail("polynomial degree above " + std::to_string(kMaxEntryDegree) +
             " (the tool's limit for an entry)");
      }
      MPoly r = MPoly::constant(nvars_, 1.0);
      for (int i = 0; i < k; ++i) r = r * base;
      return r;
    }
    return base;
  }
  MPoly atom() {
    skip();
    if (pos_ >= s_.size()) fail("unexpected end");
    char ch = s_[pos_];
    if (ch == '(') {
      if (++depth_ > kMaxNesting)
        fail("parentheses nested deeper than " + std::to_string(kMaxNesting));
      ++pos_;
      MPoly v = sum();
      if (!eat(')')) fail("missing ')'");
      --depth_;
      return v;
    }
    if (std::isdigit(static_cast<unsigned char>(ch)) || ch == '.') {
      const char* begin = s_.c_str() + pos_;
      char* end = nullptr;
      double v = std::strtod(begin, &end);
      if (end == begin) fail("bad number");
      pos_ += static_cast<std::size_t>(end - begin);
      if (!std::isfinite(v)) fail("number is not finite");
      return MPoly::constant(nvars_, v);
    }
    if (std::isalpha(static_cast<unsigned char>(ch)) || ch == '_') {
      std::size_t start = pos_;
      while (pos_ < s_.size() &&
             (std::isalnum(static_cast<unsigned char>(s_[pos_])) || s_[pos_] == '_')) {
        ++pos_;
      }
      std::string id = s_.substr(start, pos_ - start);
      auto it = names_.find(id);
      if (it == names_.end()) fail("unknown name '" + id + "'" + suggestion(id, names_));
      if (used_ != nullptr) used_->insert(id);
      return it->second;
    }
    fail("unexpected '" + std::string(1, ch) + "'");
  }

  std::string s_;
  std::string field_;
  const std::map<std::string, MPoly>& names_;
  std::size_t nvars_;
  std::set<std::string>* used_;
  std::size_t pos_ = 0;
  int depth_ = 0;
};

// A neutral tree so TOML and JSON share one reader.
using Json = nlohmann::json;

Json toml_to_json(const toml::node& n, const std::string& field, int depth = 0) {
  if (depth > kMaxNesting)
    throw SpecError(field, "tables or arrays nested deeper than " + std::to_string(kMaxNesting));
  if (auto t = n.as_table()) {
    Json j = Json::object();
    for (auto&& [k, v] : *t) {
      const std::string key(k.str());
      j[key] = toml_to_json(v, (field.empty() ? "" : field + ".") + shown_key(key), depth + 1);
    }
    return j;
  }
  if (auto a = n.as_array()) {
    Json j = Json::array();
    std::size_t i = 0;
    for (auto&& v : *a)
      j.push_back(toml_to_json(v, field + "[" + std::to_string(i++) + "]", depth + 1));
    return j;
  }
  if (auto v = n.as_floating_point()) return Json(v->get());
  if (auto v = n.as_integer()) return Json(static_cast<double>(v->get()));
  if (auto v = n.as_string()) return Json(v->get());
  if (auto v = n.as_boolean()) return Json(v->get());
  throw SpecError(field, "unsupported TOML value type (dates and times have no meaning in a spec)");
}

// An optional unit name: 1-16 characters from letters, digits and / ^ * . _ % -
// ("m", "rad/s", "N*m", "m^2"), printed after numbers in the reports and headers.
std::string unit_or_empty(const Json& t, const char* key) {
  if (!t.contains(key)) return "";
  const std::string f = std::string("plant.") + key;
  const Json& v = t[key];
  if (!v.is_string()) throw SpecError(f, "must be a string (a unit such as \"m\" or \"rad\")");
  const std::string u = v.get<std::string>();
  if (u.empty() || u.size() > 16)
    throw SpecError(f, "must be 1 to 16 characters, not " + std::to_string(u.size()));
  for (const char ch : u) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                    (ch >= '0' && ch <= '9') ||
                    std::string_view("/^*._%-").find(ch) != std::string_view::npos;
    if (!ok) {
      throw SpecError(
          f, "'" + printable(u, 16) + "': a unit is letters, digits and / ^ * . _ % - only");
    }
  }
  return u;
}

}  // namespace

std::string unit_suffix(const std::string& unit) { return unit.empty() ? "" : " " + unit; }

namespace {

std::string join(const std::string& a, const std::string& b) { return a.empty() ? b : a + "." + b; }

// Every table of the spec has a fixed set of keys: anything else is a typo or a misplaced key,
// and ignoring it would silently keep the default (a misspelt `u_limit` left the header at
// +-10 V). The message names the key, the closest allowed one and the full list.
void check_keys(const Json& obj, const std::string& field,
                std::initializer_list<const char*> allowed) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    const std::string& key = it.key();
    bool ok = false;
    for (const char* a : allowed) ok = ok || key == a;
    if (ok) continue;
    std::string list;
    for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
    std::vector<std::string> names(allowed.begin(), allowed.end());
    throw SpecError(join(field, shown_key(key)),
                    "unknown key" + suggestion(key, names) + "; allowed in " +
                        (field.empty() ? std::string("the top level") : "'" + field + "'") + ": " +
                        list);
  }
}

// A table (TOML table / JSON object); `field` names it.
const Json& table(const Json& j, const std::string& field) {
  if (!j.is_object()) throw SpecError(field, "must be a table");
  return j;
}

const Json& need(const Json& j, const std::string& key, const std::string& field) {
  if (!j.is_object() || !j.contains(key))
    throw SpecError(field.empty() ? key : field + "." + key, "missing");
  return j.at(key);
}

double number(const Json& j, const std::string& field) {
  if (!j.is_number()) throw SpecError(field, "must be a number");
  double v = j.get<double>();
  if (!std::isfinite(v)) throw SpecError(field, "must be finite (got " + std::to_string(v) + ")");
  return v;
}

double number_or(const Json& parent, const std::string& key, const std::string& field,
                 double dflt) {
  if (!parent.is_object() || !parent.contains(key)) return dflt;
  return number(parent.at(key), join(field, key));
}

std::vector<double> numbers(const Json& j, const std::string& field, std::size_t max_size) {
  if (!j.is_array()) throw SpecError(field, "must be an array of numbers");
  if (j.size() > max_size)
    throw SpecError(field, "more than " + std::to_string(max_size) + " entries");
  std::vector<double> v;
  for (std::size_t i = 0; i < j.size(); ++i)
    v.push_back(number(j[i], field + "[" + std::to_string(i) + "]"));
  return v;
}

// A name usable in expressions and in generated C++ identifiers.
bool is_identifier(const std::string& n) {
  if (n.empty() || n.size() > 64) return false;
  if (!(std::isalpha(static_cast<unsigned char>(n[0])) || n[0] == '_')) return false;
  for (char ch : n) {
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_')) return false;
  }
  return true;
}

MPoly entry(const Json& j, const std::string& field, const std::map<std::string, MPoly>& names,
            std::size_t nvars, std::set<std::string>* used = nullptr) {
  MPoly p;
  if (j.is_number()) p = MPoly::constant(nvars, number(j, field));
  else if (j.is_string()) p = ExprParser(j.get<std::string>(), field, names, nvars, used).parse();
  else throw SpecError(field, "must be a number or an expression string");
  // Finite operands can still overflow (1e200 * 1e200): an infinite enclosure would make every
  // later certificate and discretisation meaningless.
  for (const auto& [e, c] : p.terms()) {
    if (!std::isfinite(c.lower()) || !std::isfinite(c.upper())) {
      throw SpecError(field, "overflows (a coefficient is not finite over the box)");
    }
  }
  return p;
}

// ---- reference and disturbance classes -------------------------------------------------------
// A class is given either by raw coefficients `d` or by a list of `modes`; its signal either by
// `x0` (the exosystem's initial state [y, y', ..., y^(r-1)](0) in the companion form of d) or by
// amplitudes inside the mode tables. Both classes are turned into factors (root, multiplicity);
// the internal model is their least common multiple, and both signals are re-expressed as
// initial states of that one exosystem (a signal of a class is a signal of every multiple of it).

// Derivatives y^(k)(0), k = 0..K-1, of a signal of the companion exosystem d from state x0.
std::vector<double> derivatives_from_state(const std::vector<double>& d,
                                           const std::vector<double>& x0, std::size_t count) {
  const std::size_t r = d.size();
  std::vector<double> x = x0, out;
  for (std::size_t k = 0; k < count; ++k) {
    out.push_back(x[0]);
    // x' = A x: shift up, last entry -d_r x_1 - ... - d_1 x_r
    double last = 0;
    for (std::size_t j = 0; j < r; ++j) last -= d[r - 1 - j] * x[j];
    for (std::size_t j = 0; j + 1 < r; ++j) x[j] = x[j + 1];
    x[r - 1] = last;
  }
  return out;
}

// Coefficients [1, d_1, ..., d_r] of a product of factors.
std::vector<double> poly_from_factors(const std::vector<ExoFactor>& fs) {
  std::vector<double> p{1.0};
  auto mul = [&p](const std::vector<double>& q) {
    std::vector<double> out(p.size() + q.size() - 1, 0.0);
    for (std::size_t i = 0; i < p.size(); ++i) {
      for (std::size_t j = 0; j < q.size(); ++j) out[i + j] += p[i] * q[j];
    }
    p = out;
  };
  for (const auto& f : fs) {
    for (int m = 0; m < f.multiplicity; ++m) {
      if (f.root.imag() > 0) mul({1.0, -2 * f.root.real(), std::norm(f.root)});
      else mul({1.0, -f.root.real()});
    }
  }
  return p;
}

bool same_root(std::complex<double> a, std::complex<double> b) {
  return std::abs(a - b) <= kRootMergeTol * std::max(1.0, std::max(std::abs(a), std::abs(b)));
}

// Factors of a raw d: the companion matrix's eigenvalues, conjugate pairs kept once (imag > 0),
// roots within kRootMergeTol merged into one with a multiplicity (a root of multiplicity m is
// computed only to about eps^(1/m)).
std::vector<ExoFactor> factors_of(const std::vector<double>& d, const std::string& field) {
  const auto r = static_cast<Eigen::Index>(d.size());
  Eigen::MatrixXd comp = Eigen::MatrixXd::Zero(r, r);
  for (Eigen::Index j = 0; j < r; ++j) comp(0, j) = -d[static_cast<std::size_t>(j)];
  for (Eigen::Index i = 1; i < r; ++i) comp(i, i - 1) = 1.0;
  const Eigen::VectorXcd ev = comp.eigenvalues();
  std::vector<ExoFactor> fs;
  for (Eigen::Index i = 0; i < ev.size(); ++i) {
    std::complex<double> z = ev(i);
    if (!std::isfinite(z.real()) || !std::isfinite(z.imag()))
      throw SpecError(field, "the roots of d(s) are not computable (coefficients too large)");
    if (z.imag() < -kRootMergeTol * std::max(1.0, std::abs(z))) continue;  // the conjugate
    if (std::abs(z.imag()) <= kRootMergeTol * std::max(1.0, std::abs(z))) z = {z.real(), 0.0};
    bool merged = false;
    for (auto& f : fs) {
      if (same_root(f.root, z)) {
        ++f.multiplicity;
        merged = true;
        break;
      }
    }
    if (!merged) {
      std::ostringstream os;
      os << "root " << fmt_g(z.real());
      if (z.imag() > 0) os << "+-" << fmt_g(z.imag()) << "j";
      fs.push_back({z, 1, os.str(), field});
    }
  }
  return fs;
}

const char* const kModeNames[] = {"step", "ramp", "sine"};

std::string describe(const std::vector<ExoFactor>& fs) {
  std::string out;
  for (const auto& f : fs) {
    out += (out.empty() ? "" : ", ") + f.label;
    if (f.multiplicity > 1 && f.label.rfind("root", 0) == 0)
      out += " (x" + std::to_string(f.multiplicity) + ")";
  }
  return out;
}

// One class: [reference] or [disturbance]. `fallback`: the class used when the table gives
// neither d nor modes (the disturbance defaults to the reference's class).
ExoClass parse_class(const Json& tbl, const std::string& field, const ExoClass* fallback) {
  ExoClass c;
  c.field = field;
  const bool has_d = tbl.contains("d"), has_modes = tbl.contains("modes");
  if (has_d && has_modes)
    throw SpecError(field + ".modes", "give either '" + field + ".d' or '" + field + ".modes'");
  bool amplitudes = false;
  // per-mode signal derivatives (amplitude form), summed
  std::vector<std::function<double(std::size_t)>> parts;
  if (has_modes) {
    const Json& ms = tbl["modes"];
    const std::string fm = field + ".modes";
    if (!ms.is_array() || ms.empty())
      throw SpecError(fm,
                      "must be a non-empty array of modes (\"step\", \"ramp\", "
                      "{sine = {omega = ...}})");
    if (ms.size() > kMaxRefOrder)
      throw SpecError(fm, "more than " + std::to_string(kMaxRefOrder) + " modes");
    for (std::size_t i = 0; i < ms.size(); ++i) {
      const std::string fi = fm + "[" + std::to_string(i) + "]";
      std::string kind;
      const Json* args = nullptr;
      if (ms[i].is_string()) {
        kind = ms[i].get<std::string>();
      } else if (ms[i].is_object() && ms[i].size() == 1) {
        kind = ms[i].begin().key();
        args = &ms[i].begin().value();
        if (!args->is_object())
          throw SpecError(fi + "." + shown_key(kind), "must be a table of the mode's settings");
      } else {
        throw SpecError(fi,
                        "must be a mode name (\"step\", \"ramp\") or a table with one mode, "
                        "e.g. {sine = {omega = 0.2}}");
      }
      const std::string fk = fi + "." + shown_key(kind);
      ExoFactor f;
      f.field = fi;
      if (kind == "step" || kind == "ramp") {
        const bool ramp = kind == "ramp";
        f.root = 0.0;
        f.multiplicity = ramp ? 2 : 1;
        f.label = kind;
        double a0 = 0, a1 = 0;
        if (args != nullptr) {
          if (ramp) {
            check_keys(*args, fk, {"slope", "offset"});
            a0 = number_or(*args, "offset", fk, 0.0);
            a1 = number_or(*args, "slope", fk, 0.0);
          } else {
            check_keys(*args, fk, {"value"});
            a0 = number_or(*args, "value", fk, 0.0);
          }
          amplitudes = amplitudes || !args->empty();
        }
        parts.emplace_back([a0, a1](std::size_t k) { return k == 0 ? a0 : k == 1 ? a1 : 0.0; });
      } else if (kind == "sine") {
        if (args == nullptr || !args->contains("omega"))
          throw SpecError(fk + ".omega",
                          "a sine needs its frequency: {sine = {omega = W}} (rad/s)");
        check_keys(*args, fk, {"omega", "amplitude", "phase"});
        const double w = number((*args)["omega"], fk + ".omega");
        if (!(w > 0))
          throw SpecError(fk + ".omega",
                          "must be > 0 rad/s (got " + fmt_g(w) +
                              "; a zero frequency is a \"step\", a negative one the same sine)");
        const double amp = number_or(*args, "amplitude", fk, 0.0);
        const double ph = number_or(*args, "phase", fk, 0.0);
        amplitudes = amplitudes || args->contains("amplitude") || args->contains("phase");
        f.root = {0.0, w};
        f.label = "sine(omega=" + fmt_g(w) + ")";
        parts.emplace_back([w, amp, ph](std::size_t k) {
          return amp * std::pow(w, static_cast<double>(k)) *
                 std::sin(ph + static_cast<double>(k) * kPi / 2);
        });
      } else {
        throw SpecError(fi, "unknown mode '" + printable(kind, 64) + "'" +
                                suggestion(kind, kModeNames) + "; modes: step, ramp, sine");
      }
      // Repeated modes: the zero root may repeat (step + ramp = the class of parabolas); a
      // repeated sine (t sin(omega t), a resonance) is not a class the tool supports.
      bool merged = false;
      for (auto& g : c.factors) {
        if (!same_root(g.root, f.root)) continue;
        if (f.root.imag() != 0) {
          throw SpecError(fi, "repeated mode " + f.label + " (also " + g.field +
                                  "): t sin(omega t) classes are not supported");
        }
        g.multiplicity += f.multiplicity;
        g.label = "zero root (x" + std::to_string(g.multiplicity) + ": " + g.label + " + " +
                  f.label + ")";
        merged = true;
      }
      if (!merged) c.factors.push_back(f);
    }
    c.d = poly_from_factors(c.factors);
    c.d.erase(c.d.begin());
    if (c.d.size() > kMaxRefOrder)
      throw SpecError(fm, "order r = " + std::to_string(c.d.size()) + " above the tool's limit " +
                              std::to_string(kMaxRefOrder));
  } else if (has_d) {
    c.d = numbers(tbl["d"], field + ".d", kMaxRefOrder);
    if (c.d.empty()) throw SpecError(field + ".d", "r = 0: the model needs r >= 1 coefficients");
    c.factors = factors_of(c.d, field + ".d");
    c.raw_d = true;
  } else if (fallback != nullptr) {
    c.d = fallback->d;
    c.factors = fallback->factors;
    c.raw_d = fallback->raw_d;
  } else {
    throw SpecError(field + ".d",
                    "missing: give '" + field + ".d' (coefficients) or '" + field + ".modes'");
  }
  const std::size_t r = c.d.size();
  if (tbl.contains("x0")) {
    if (amplitudes)
      throw SpecError(field + ".x0", "give the signal either as x0 or as amplitudes in " + field +
                                         ".modes, not both");
    c.x0 = numbers(tbl["x0"], field + ".x0", kMaxRefOrder);
    if (c.x0.size() != r) {
      throw SpecError(field + ".x0",
                      "must have r = " + std::to_string(r) + " entries (the order of " +
                          (has_modes ? "the modes [" + describe(c.factors) + "]" : "d") +
                          "), got " + std::to_string(c.x0.size()));
    }
  } else {
    c.x0.assign(r, 0.0);
    for (std::size_t k = 0; k < r; ++k) {
      for (const auto& part : parts) c.x0[k] += part(k);
    }
  }
  for (std::size_t k = 0; k < r; ++k) {
    if (!std::isfinite(c.x0[k]))
      throw SpecError(field + ".x0", "the signal's state overflows (entry " + std::to_string(k) +
                                         " is not finite)");
  }
  return c;
}

void parse_classes(const Json& root, Spec& s) {
  const Json& ref = table(need(root, "reference", ""), "reference");
  check_keys(ref, "reference", {"d", "modes", "x0"});
  s.ref_class = parse_class(ref, "reference", nullptr);
  if (root.contains("disturbance")) {
    const Json& dj = table(root["disturbance"], "disturbance");
    check_keys(dj, "disturbance", {"d", "modes", "x0"});
    s.dist_class = parse_class(dj, "disturbance", &s.ref_class);
  } else {
    s.dist_class = s.ref_class;
    s.dist_class.field = "disturbance";
    s.dist_class.x0.assign(s.ref_class.d.size(), 0.0);
  }
  // Internal model: lcm of the two classes, each distinct root with its larger multiplicity.
  std::vector<ExoFactor> im = s.ref_class.factors;
  bool grew = false;
  for (const auto& f : s.dist_class.factors) {
    bool found = false;
    for (auto& g : im) {
      if (!same_root(g.root, f.root)) continue;
      found = true;
      if (f.multiplicity > g.multiplicity) {
        g.multiplicity = f.multiplicity;
        g.label = f.label;
        g.field = f.field;
        grew = true;
      }
    }
    if (!found) {
      im.push_back(f);
      grew = true;
    }
  }
  s.im_factors = im;
  if (!grew) {
    s.ref_d = s.ref_class.d;  // the reference's own coefficients, exactly as given
  } else {
    bool dist_holds_all = true;  // the disturbance's class is the lcm: keep its coefficients
    for (const auto& g : im) {
      bool in = false;
      for (const auto& f : s.dist_class.factors)
        in = in || (same_root(f.root, g.root) && f.multiplicity >= g.multiplicity);
      dist_holds_all = dist_holds_all && in;
    }
    if (dist_holds_all) {
      s.ref_d = s.dist_class.d;
    } else {
      s.ref_d = poly_from_factors(im);
      s.ref_d.erase(s.ref_d.begin());
    }
  }
  const std::size_t r = s.ref_d.size();
  if (r > kMaxRefOrder) {
    throw SpecError("disturbance",
                    "the internal model (lcm of the reference and disturbance "
                    "classes) has order " +
                        std::to_string(r) + ", above the tool's limit " +
                        std::to_string(kMaxRefOrder));
  }
  for (const double c : s.ref_d) {
    if (!std::isfinite(c))
      throw SpecError("disturbance",
                      "the internal model's coefficients (lcm of the reference "
                      "and disturbance classes) overflow");
  }
  s.ref_x0 = derivatives_from_state(s.ref_class.d, s.ref_class.x0, r);
  s.dist_x0 = derivatives_from_state(s.dist_class.d, s.dist_class.x0, r);
  for (std::size_t k = 0; k < r; ++k) {
    if (!std::isfinite(s.ref_x0[k]))
      throw SpecError("reference.x0",
                      "the signal's derivatives overflow in the internal model's "
                      "exosystem (entry " +
                          std::to_string(k) + ")");
    if (!std::isfinite(s.dist_x0[k]))
      throw SpecError("disturbance.x0",
                      "the signal's derivatives overflow in the internal "
                      "model's exosystem (entry " +
                          std::to_string(k) + ")");
  }
}

// [robustness]: margin, and per-parameter tables {name = value} of limits and extensions. The
// defaults (no table, or a key left out) leave the design box equal to Q.
void parse_robustness(const Json& root, Spec& s) {
  const std::size_t l = s.l();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  Robustness& rb = s.robust;
  rb.physical_min.assign(l, -kInf);
  rb.physical_max.assign(l, kInf);
  rb.design_min.assign(l, kInf);
  rb.design_max.assign(l, -kInf);
  if (!root.contains("robustness")) return;
  const Json& t = table(root["robustness"], "robustness");
  check_keys(t, "robustness",
             {"margin", "physical_min", "physical_max", "design_min", "design_max"});
  rb.present = true;
  rb.margin = number_or(t, "margin", "robustness", 1.0);
  if (!(rb.margin >= 1.0 && rb.margin <= kMaxRobustMargin))
    throw SpecError("robustness.margin", "must be in [1, " + fmt_g(kMaxRobustMargin) +
                                             "] (the scale of the box about its centre; got " +
                                             fmt_g(rb.margin) + ")");
  std::vector<std::string> names;
  for (const auto& p : s.params) names.push_back(p.name);
  auto per_param = [&](const char* key, std::vector<double>& out) {
    if (!t.contains(key)) return;
    const std::string f = std::string("robustness.") + key;
    const Json& tb = table(t[key], f);
    for (auto it = tb.begin(); it != tb.end(); ++it) {
      const auto pos = std::find(names.begin(), names.end(), it.key());
      if (pos == names.end()) {
        std::string list;
        for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
        throw SpecError(
            f + "." + shown_key(it.key()),
            "not an uncertain parameter" + suggestion(it.key(), names) + "; the box has: " + list);
      }
      out[static_cast<std::size_t>(pos - names.begin())] = number(it.value(), f + "." + it.key());
    }
  };
  per_param("physical_min", rb.physical_min);
  per_param("physical_max", rb.physical_max);
  per_param("design_min", rb.design_min);
  per_param("design_max", rb.design_max);
  for (std::size_t i = 0; i < l; ++i) {
    const Param& p = s.params[i];
    const std::string& n = p.name;
    if (rb.physical_min[i] > p.lo)
      throw SpecError(
          "robustness.physical_min." + n,
          "must be <= the box's min " + fmt_g(p.lo) + " (got " + fmt_g(rb.physical_min[i]) + ")");
    if (rb.physical_max[i] < p.hi)
      throw SpecError(
          "robustness.physical_max." + n,
          "must be >= the box's max " + fmt_g(p.hi) + " (got " + fmt_g(rb.physical_max[i]) + ")");
    if (std::isfinite(rb.design_min[i]) &&
        !(rb.design_min[i] <= p.lo && rb.design_min[i] >= rb.physical_min[i]))
      throw SpecError("robustness.design_min." + n,
                      "must be in [physical_min, min] = [" + fmt_g(rb.physical_min[i]) + ", " +
                          fmt_g(p.lo) + "] (it extends the box downwards; got " +
                          fmt_g(rb.design_min[i]) + ")");
    if (std::isfinite(rb.design_max[i]) &&
        !(rb.design_max[i] >= p.hi && rb.design_max[i] <= rb.physical_max[i]))
      throw SpecError("robustness.design_max." + n,
                      "must be in [max, physical_max] = [" + fmt_g(p.hi) + ", " +
                          fmt_g(rb.physical_max[i]) + "] (it extends the box upwards; got " +
                          fmt_g(rb.design_max[i]) + ")");
  }
}

void parse_sensors(const Json& root, Spec& s) {
  for (std::size_t i = 0; i < s.n(); ++i) s.sensors.measured.push_back(i);
  if (!root.contains("sensors")) return;
  const Json& t = table(root["sensors"], "sensors");
  check_keys(t, "sensors",
             {"measured", "observer_bandwidth_hz", "difference_cutoff_hz", "observer_channel"});
  s.sensors.present = true;
  if (t.contains("measured")) {
    const Json& m = t["measured"];
    if (!m.is_array()) throw SpecError("sensors.measured", "must be an array of state names");
    if (m.empty())
      throw SpecError("sensors.measured",
                      "is empty: at least one state must be measured (allowed: the names of "
                      "plant.states)");
    std::vector<bool> seen(s.n(), false);
    s.sensors.measured.clear();
    for (std::size_t k = 0; k < m.size(); ++k) {
      const std::string f = "sensors.measured[" + std::to_string(k) + "]";
      if (!m[k].is_string()) throw SpecError(f, "must be a state name (a string)");
      const std::string name = m[k].get<std::string>();
      std::size_t idx = s.n();
      for (std::size_t i = 0; i < s.n(); ++i) {
        if (s.states[i] == name) idx = i;
      }
      if (idx == s.n()) {
        std::string list;
        for (const auto& x : s.states) list += (list.empty() ? "" : ", ") + x;
        throw SpecError(f, "unknown state '" + printable(name, 64) + "'" +
                               suggestion(name, s.states) + "; plant.states: " + list);
      }
      if (seen[idx]) throw SpecError(f, "duplicate state '" + name + "'");
      seen[idx] = true;
    }
    for (std::size_t i = 0; i < s.n(); ++i) {
      if (seen[i]) s.sensors.measured.push_back(i);
    }
  }
  for (const char* key : {"observer_bandwidth_hz", "difference_cutoff_hz"}) {
    const double v = number_or(t, key, "sensors", 0.0);
    if (t.contains(key) && !(v > 0))
      throw SpecError(std::string("sensors.") + key, "must be > 0 Hz (got " + fmt_g(v) + ")");
    (std::string(key) == "observer_bandwidth_hz" ? s.sensors.observer_bandwidth_hz
                                                 : s.sensors.difference_cutoff_hz) = v;
  }
  if (t.contains("observer_channel")) {
    const Json& c = t["observer_channel"];
    std::string list;
    for (std::size_t i : s.sensors.measured) list += (list.empty() ? "" : ", ") + s.states[i];
    if (!c.is_string())
      throw SpecError("sensors.observer_channel",
                      "must be a measured state's name (one of: " + list + ")");
    const std::string name = c.get<std::string>();
    bool ok = false;
    for (std::size_t i : s.sensors.measured) ok = ok || s.states[i] == name;
    if (!ok)
      throw SpecError(
          "sensors.observer_channel",
          "'" + printable(name, 64) + "' is not a measured state (one of: " + list + ")");
    s.sensors.observer_channel = name;
  }
}

Spec from_tree(const Json& root, const std::string& source) {
  Spec s;
  s.source = source;
  table(root, "(file)");
  check_keys(root, "",
             {"name", "plant", "uncertain", "reference", "disturbance", "target", "synthesis",
              "fixed_point", "paper", "actuator", "robustness", "sensors"});
  if (root.contains("name")) {
    const Json& nm = root["name"];
    if (!nm.is_string() || !is_identifier(nm.get<std::string>())) {
      throw SpecError(
          "name",
          "must be a name of letters, digits and '_' (up to 64, not starting with a digit): "
          "it names the generated header's namespace");
    }
    s.name = nm.get<std::string>();
  } else {
    s.name = "plant";
  }

  // uncertainty box
  const Json& unc = need(root, "uncertain", "");
  if (!unc.is_array()) throw SpecError("uncertain", "must be an array of tables ([[uncertain]])");
  if (unc.empty()) throw SpecError("uncertain", "the uncertainty box is empty (no parameters)");
  if (unc.size() > kMaxParams) {
    throw SpecError("uncertain", std::to_string(unc.size()) +
                                     " parameters: the tool handles at most " +
                                     std::to_string(kMaxParams) + " (its grids have 9^l points)");
  }
  for (std::size_t i = 0; i < unc.size(); ++i) {
    const std::string f = "uncertain[" + std::to_string(i) + "]";
    const Json& u = table(unc[i], f);
    check_keys(u, f, {"name", "min", "max", "nominal"});
    Param p;
    const Json& nm = need(u, "name", f);
    if (!nm.is_string() || !is_identifier(nm.get<std::string>())) {
      throw SpecError(
          f + ".name",
          "must be a name of letters, digits and '_' (up to 64, not starting with a digit)");
    }
    p.name = nm.get<std::string>();
    p.lo = number(need(u, "min", f), f + ".min");
    p.hi = number(need(u, "max", f), f + ".max");
    if (p.lo > p.hi) throw SpecError(f + ".min", "inverted box: min > max for '" + p.name + "'");
    if (!std::isfinite(p.hi - p.lo)) throw SpecError(f + ".max", "max - min overflows");
    p.nominal = number_or(u, "nominal", f, p.lo);
    if (p.nominal < p.lo || p.nominal > p.hi) throw SpecError(f + ".nominal", "outside [min, max]");
    for (const auto& q : s.params) {
      if (q.name == p.name) throw SpecError(f + ".name", "duplicate parameter '" + p.name + "'");
    }
    s.params.push_back(p);
  }
  const std::size_t l = s.params.size();

  const Json& plant = table(need(root, "plant", ""), "plant");
  check_keys(plant, "plant",
             {"states", "constants", "A", "b", "c", "d", "output_unit", "input_unit"});
  s.output_unit = unit_or_empty(plant, "output_unit");
  s.input_unit = unit_or_empty(plant, "input_unit");
  std::map<std::string, MPoly> names;
  if (plant.contains("constants")) {
    const Json& cs = table(plant["constants"], "plant.constants");
    for (auto it = cs.begin(); it != cs.end(); ++it) {
      if (!is_identifier(it.key())) {
        throw SpecError("plant.constants",
                        "'" + printable(it.key(), 64) +
                            "' is not a name usable in expressions "
                            "(letters, digits and '_', not starting with a digit)");
      }
      MPoly v = entry(it.value(), "plant.constants." + it.key(), {}, l);
      names[it.key()] = v;
    }
  }
  for (std::size_t i = 0; i < l; ++i) {
    const auto& p = s.params[i];
    if (names.count(p.name))
      throw SpecError("uncertain[" + std::to_string(i) + "].name", "clashes with a constant");
    names[p.name] = MPoly::affine_var(l, i, p.lo, p.hi - p.lo);
  }
  const Json& st = need(plant, "states", "plant");
  if (!st.is_array() || st.empty())
    throw SpecError("plant.states", "must be a non-empty array of names");
  if (st.size() > kMaxStates) {
    throw SpecError("plant.states", std::to_string(st.size()) +
                                        " states: the tool handles at most " +
                                        std::to_string(kMaxStates));
  }
  for (std::size_t i = 0; i < st.size(); ++i) {
    const std::string f = "plant.states[" + std::to_string(i) + "]";
    if (!st[i].is_string() || st[i].get<std::string>().empty())
      throw SpecError(f, "must be a non-empty string");
    const std::string x = st[i].get<std::string>();
    for (const auto& y : s.states) {
      if (x == y) throw SpecError(f, "duplicate state '" + x + "'");
    }
    s.states.push_back(x);
  }
  const std::size_t n = s.states.size();
  std::set<std::string> used;  // the uncertain parameters the plant's entries name
  const Json& ja = need(plant, "A", "plant");
  if (!ja.is_array() || ja.size() != n)
    throw SpecError("plant.A", "must have " + std::to_string(n) + " rows (one per state)");
  for (std::size_t i = 0; i < n; ++i) {
    const std::string fr = "plant.A[" + std::to_string(i) + "]";
    if (!ja[i].is_array() || ja[i].size() != n)
      throw SpecError(fr, "must have " + std::to_string(n) + " entries");
    std::vector<MPoly> row;
    for (std::size_t j = 0; j < n; ++j)
      row.push_back(entry(ja[i][j], fr + "[" + std::to_string(j) + "]", names, l, &used));
    s.a.push_back(row);
  }
  auto vec = [&](const char* key) {
    const std::string f = std::string("plant.") + key;
    const Json& jv = need(plant, key, "plant");
    if (!jv.is_array() || jv.size() != n)
      throw SpecError(f, "must have " + std::to_string(n) + " entries");
    std::vector<MPoly> v;
    for (std::size_t j = 0; j < n; ++j)
      v.push_back(entry(jv[j], f + "[" + std::to_string(j) + "]", names, l, &used));
    return v;
  };
  s.b = vec("b");
  s.c = vec("c");
  s.d = vec("d");

  // An uncertain parameter that no entry names widens the box for nothing (every grid and
  // certificate would carry a dimension the loop does not depend on): almost always a typo.
  for (std::size_t i = 0; i < l; ++i) {
    if (used.count(s.params[i].name) == 0) {
      throw SpecError("uncertain[" + std::to_string(i) + "].name",
                      "parameter '" + s.params[i].name +
                          "' appears nowhere in plant.A, plant.b, plant.c or plant.d");
    }
  }

  parse_classes(root, s);
  const std::size_t r = s.r();

  if (root.contains("target")) {
    const Json& t = table(root["target"], "target");
    check_keys(t, "target", {"rate_hz", "delay_samples", "u_limit"});
    s.rate_hz = number_or(t, "rate_hz", "target", s.rate_hz);
    double dl = number_or(t, "delay_samples", "target", s.delay);
    if (dl != 0.0 && dl != 1.0) throw SpecError("target.delay_samples", "must be 0 or 1");
    s.delay = static_cast<int>(dl);
    s.u_limit = number_or(t, "u_limit", "target", s.u_limit);
    if (!(s.u_limit > 0)) throw SpecError("target.u_limit", "must be > 0");
  }
  if (root.contains("synthesis")) {
    const Json& y = table(root["synthesis"], "synthesis");
    check_keys(
        y, "synthesis",
        {"min_decay_rate", "rate_margin", "duration_s", "tail_window_s", "tail_error_limit"});
    s.min_decay_rate = number_or(y, "min_decay_rate", "synthesis", s.min_decay_rate);
    s.sim_duration = number_or(y, "duration_s", "synthesis", s.sim_duration);
    s.rate_margin = number_or(y, "rate_margin", "synthesis", s.rate_margin);
    if (!(s.rate_margin >= 1.0 && s.rate_margin <= 100.0))
      throw SpecError("synthesis.rate_margin", "must be in [1, 100]");
    s.tail_window = number_or(y, "tail_window_s", "synthesis", s.tail_window);
    s.tail_error_limit = number_or(y, "tail_error_limit", "synthesis", s.tail_error_limit);
    if (!(s.tail_error_limit > 0)) throw SpecError("synthesis.tail_error_limit", "must be > 0");
    if (!(s.min_decay_rate >= 0)) throw SpecError("synthesis.min_decay_rate", "must be >= 0");
    if (!(s.sim_duration > s.tail_window) || !(s.tail_window > 0))
      throw SpecError("synthesis.duration_s", "must exceed tail_window_s > 0");
  }
  // The spec's rate must be meaningful for an analysis; what a synthesis needs beyond that
  // (rate / rate_margin, the simulation length) is checked for the rate it actually uses.
  if (const std::string why = rate_problem(s, s.rate_hz, false); !why.empty())
    throw SpecError("target.rate_hz", why);
  s.state_range.assign(n, 1.0);
  s.output_range = 1.0;
  if (root.contains("fixed_point")) {
    const Json& fp = table(root["fixed_point"], "fixed_point");
    check_keys(fp, "fixed_point", {"state_range", "output_range"});
    if (fp.contains("state_range"))
      s.state_range = numbers(fp["state_range"], "fixed_point.state_range", kMaxStates);
    if (s.state_range.size() != n)
      throw SpecError("fixed_point.state_range", "must have n = " + std::to_string(n) + " entries");
    for (std::size_t j = 0; j < n; ++j) {
      if (!(s.state_range[j] > 0))
        throw SpecError("fixed_point.state_range[" + std::to_string(j) + "]", "must be > 0");
    }
    s.output_range = number_or(fp, "output_range", "fixed_point", s.output_range);
    if (!(s.output_range > 0)) throw SpecError("fixed_point.output_range", "must be > 0");
  }
  if (root.contains("paper")) {
    const Json& pp = table(root["paper"], "paper");
    check_keys(pp, "paper", {"eps"});
    if (pp.contains("eps")) {
      s.paper_eps = numbers(pp["eps"], "paper.eps", kMaxStates + kMaxRefOrder);
      if (s.paper_eps.size() != n + r)
        throw SpecError("paper.eps", "must have n + r = " + std::to_string(n + r) + " entries");
      for (std::size_t i = 0; i < s.paper_eps.size(); ++i) {
        if (!(s.paper_eps[i] > 0))
          throw SpecError("paper.eps[" + std::to_string(i) + "]", "must be > 0");
      }
    }
  }
  if (root.contains("actuator")) {
    const Json& a = table(root["actuator"], "actuator");
    check_keys(a, "actuator", {"spool_natural_freq_hz", "spool_damping", "spool_damping_max"});
    s.actuator.present = true;
    s.actuator.natural_freq_hz =
        number(need(a, "spool_natural_freq_hz", "actuator"), "actuator.spool_natural_freq_hz");
    if (!(s.actuator.natural_freq_hz > 0 && s.actuator.natural_freq_hz <= kMaxSpoolHz))
      throw SpecError("actuator.spool_natural_freq_hz",
                      "must be in (0, " + fmt_g(kMaxSpoolHz) + "] Hz (got " +
                          fmt_g(s.actuator.natural_freq_hz) + ")");
    s.actuator.damping = number(need(a, "spool_damping", "actuator"), "actuator.spool_damping");
    if (!(s.actuator.damping > 0 && s.actuator.damping <= kMaxSpoolDamping))
      throw SpecError("actuator.spool_damping", "must be in (0, " + fmt_g(kMaxSpoolDamping) +
                                                    "] (got " + fmt_g(s.actuator.damping) + ")");
    s.actuator.damping_max = number_or(a, "spool_damping_max", "actuator", s.actuator.damping);
    if (!(s.actuator.damping_max >= s.actuator.damping &&
          s.actuator.damping_max <= kMaxSpoolDamping))
      throw SpecError("actuator.spool_damping_max",
                      "must be in [spool_damping, " + fmt_g(kMaxSpoolDamping) + "] = [" +
                          fmt_g(s.actuator.damping) + ", " + fmt_g(kMaxSpoolDamping) + "] (got " +
                          fmt_g(s.actuator.damping_max) + ")");
  }
  parse_robustness(root, s);
  parse_sensors(root, s);
  return s;
}

}  // namespace

std::vector<double> Spec::to_t(const std::vector<double>& q) const {
  std::vector<double> t(l());
  for (std::size_t i = 0; i < l(); ++i) {
    const double w = params[i].hi - params[i].lo;
    t[i] = w > 0 ? (q[i] - params[i].lo) / w : 0.0;
  }
  return t;
}

std::vector<double> Spec::to_q(const std::vector<double>& t) const {
  std::vector<double> q(l());
  for (std::size_t i = 0; i < l(); ++i) q[i] = params[i].lo + (params[i].hi - params[i].lo) * t[i];
  return q;
}

std::vector<std::size_t> Spec::measured() const {
  if (!sensors.measured.empty()) return sensors.measured;
  std::vector<std::size_t> all;
  for (std::size_t i = 0; i < n(); ++i) all.push_back(i);
  return all;
}

std::vector<double> Spec::nominal_t() const {
  std::vector<double> q;
  for (const auto& p : params) q.push_back(p.nominal);
  return to_t(q);
}

Spec parse_spec_toml(const std::string& text, const std::string& source) {
  // toml++ 3.3 (Debian 12) reaches __builtin_unreachable in its Unicode whitespace test for
  // most non-ASCII characters outside strings (U+00E9 at the top level; found by the spec
  // fuzzer under UBSan): undefined behaviour. A spec needs only ASCII, so other bytes are refused
  // before the TOML reader sees them (JSON specs do not go through toml++).
  std::size_t line = 1, col = 1;
  for (const char ch : text) {
    if (static_cast<unsigned char>(ch) >= 0x80) {
      throw SpecError("(file)", "non-ASCII character at line " + std::to_string(line) +
                                    ", column " + std::to_string(col) +
                                    " (a TOML spec must be ASCII, comments included)");
    }
    if (ch == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  toml::table tbl;
  try {
    tbl = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    std::ostringstream os;
    os << e.description() << " at line " << e.source().begin.line << ", column "
       << e.source().begin.column;
    throw SpecError("(file)", "malformed TOML: " + os.str());
  }
  return from_tree(toml_to_json(tbl, ""), source);
}

Spec parse_spec_json(const std::string& text, const std::string& source) {
  Json j;
  try {
    j = Json::parse(text);
  } catch (const std::exception& e) {
    throw SpecError("(file)", std::string("malformed JSON: ") + e.what());
  }
  return from_tree(j, source);
}

Spec load_spec(const std::string& path) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(st))
    throw SpecError("(file)", "cannot open '" + path + "': no such file");
  if (std::filesystem::is_directory(st))
    throw SpecError("(file)", "'" + path + "' is a directory, not a spec file");
  if (!std::filesystem::is_regular_file(st))
    throw SpecError("(file)", "'" + path + "' is not a regular file");
  if (std::filesystem::file_size(path, ec) > kMaxSpecBytes) {
    throw SpecError(
        "(file)", "'" + path + "' is larger than " + std::to_string(kMaxSpecBytes / 1024) + " KiB");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SpecError("(file)", "cannot open '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw SpecError("(file)", "cannot read '" + path + "'");
  const std::string text = ss.str();
  if (text.find_first_not_of(" \t\r\n") == std::string::npos)
    throw SpecError("(file)", "'" + path + "' is empty");
  if (path.size() >= 5 && path.substr(path.size() - 5) == ".json")
    return parse_spec_json(text, path);
  return parse_spec_toml(text, path);
}

std::string class_summary(const Spec& s) {
  std::ostringstream os;
  os << "d(s) = s^" << s.r();
  for (std::size_t i = 0; i < s.r(); ++i) {
    const double c = s.ref_d[i];
    if (c == 0) continue;
    const std::size_t p = s.r() - 1 - i;
    os << (c < 0 ? " - " : " + ") << fmt_g(std::abs(c));
    if (p > 0) os << " s";
    if (p > 1) os << '^' << p;
  }
  os << " (r = " << s.r() << ": lcm of reference [" << describe(s.ref_class.factors)
     << "] and disturbance [" << describe(s.dist_class.factors) << "])";
  return os.str();
}

RateRange rate_range(const Spec& s) {
  RateRange rr;
  rr.hi = kMaxRateHz;
  rr.lo = kMinRateHz;
  rr.why_lo =
      "the tool's lower limit";  // the discretisation also refuses rates where it is inaccurate
  // Nyquist for the reference model: a sample rate at or below omega_max / pi aliases the
  // reference (the sampled internal model sees a lower frequency; at omega T = k pi it loses the
  // mode altogether), so "tracking" at such a rate has no meaning.
  const auto r = static_cast<Eigen::Index>(s.r());
  if (r > 0) {
    Eigen::MatrixXd comp = Eigen::MatrixXd::Zero(r, r);
    for (Eigen::Index j = 0; j < r; ++j) comp(0, j) = -s.ref_d[static_cast<std::size_t>(j)];
    for (Eigen::Index i = 1; i < r; ++i) comp(i, i - 1) = 1.0;
    const Eigen::VectorXcd ev = comp.eigenvalues();
    double w = 0;
    for (Eigen::Index i = 0; i < ev.size(); ++i) w = std::max(w, std::abs(ev(i).imag()));
    if (std::isfinite(w) && w / kPi > rr.lo) {
      rr.lo = w / kPi;
      rr.why_lo = "the reference model's Nyquist rate, " + fmt_g(w) + " rad/s / pi";
    }
  }
  return rr;
}

std::string rate_problem(const Spec& s, double rate_hz, bool synthesis) {
  const RateRange rr = rate_range(s);
  if (!std::isfinite(rate_hz) || !(rate_hz > rr.lo) || !(rate_hz <= rr.hi)) {
    return "must be a finite rate in (" + fmt_g(rr.lo) + ", " + fmt_g(rr.hi) +
           "] Hz (lower end: " + rr.why_lo + ")";
  }
  if (!synthesis) return "";
  if (!(rate_hz / s.rate_margin > rr.lo)) {
    return "the synthesis also checks rate / synthesis.rate_margin = " + fmt_g(rate_hz) + " / " +
           fmt_g(s.rate_margin) + " = " + fmt_g(rate_hz / s.rate_margin) +
           " Hz, which is not above " + fmt_g(rr.lo) + " Hz (" + rr.why_lo + ")";
  }
  if (s.sim_duration * rate_hz > kMaxSimSteps) {
    return "the synthesis simulates synthesis.duration_s = " + fmt_g(s.sim_duration) + " s at " +
           fmt_g(rate_hz) + " Hz = " + fmt_g(s.sim_duration * rate_hz) +
           " steps per vertex and evaluation; at most " + fmt_g(kMaxSimSteps);
  }
  return "";
}

PlantAt plant_at(const Spec& s, const std::vector<double>& t) {
  const auto n = static_cast<Eigen::Index>(s.n());
  PlantAt p{Eigen::MatrixXd(n, n), Eigen::VectorXd(n), Eigen::VectorXd(n), Eigen::RowVectorXd(n)};
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) p.a(i, j) = s.a[i][j].eval_mid(t);
    p.b(i) = s.b[i].eval_mid(t);
    p.c(i) = s.c[i].eval_mid(t);
    p.d(i) = s.d[i].eval_mid(t);
  }
  return p;
}

}  // namespace imptrack::design
