#include "spec.hpp"

#include <cctype>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>
#include <toml++/toml.h>

namespace imptrack::design {

namespace {

// ---- expression parser: numbers, names, + - * / ^int, parentheses, unary minus ----------------
class ExprParser {
 public:
  ExprParser(std::string text, std::string field, const std::map<std::string, MPoly>& names,
             std::size_t nvars)
      : s_(std::move(text)), field_(std::move(field)), names_(names), nvars_(nvars) {}

  MPoly parse() {
    MPoly v = sum();
    skip();
    if (pos_ != s_.size()) fail("unexpected '" + std::string(1, s_[pos_]) + "'");
    return v;
  }

 private:
  [[noreturn]] void fail(const std::string& m) const {
    throw SpecError(field_, "in expression \"" + s_ + "\": " + m);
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
        v = v * unary();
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
    if (eat('-')) return -unary();
    if (eat('+')) return unary();
    return power();
  }
  MPoly power() {
    MPoly base = atom();
    if (eat('^')) {
      skip();
      std::size_t start = pos_;
      while (pos_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[pos_]))) ++pos_;
      if (start == pos_) fail("exponent must be a non-negative integer literal");
      int k = std::stoi(s_.substr(start, pos_ - start));
      if (k > 16) fail("exponent too large");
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
      ++pos_;
      MPoly v = sum();
      if (!eat(')')) fail("missing ')'");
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
      if (it == names_.end()) fail("unknown name '" + id + "'");
      return it->second;
    }
    fail("unexpected '" + std::string(1, ch) + "'");
  }

  std::string s_;
  std::string field_;
  const std::map<std::string, MPoly>& names_;
  std::size_t nvars_;
  std::size_t pos_ = 0;
};

// A neutral tree so TOML and JSON share one reader.
using Json = nlohmann::json;

Json toml_to_json(const toml::node& n, const std::string& field) {
  if (auto t = n.as_table()) {
    Json j = Json::object();
    for (auto&& [k, v] : *t) j[std::string(k.str())] = toml_to_json(v, field + "." + std::string(k.str()));
    return j;
  }
  if (auto a = n.as_array()) {
    Json j = Json::array();
    std::size_t i = 0;
    for (auto&& v : *a) j.push_back(toml_to_json(v, field + "[" + std::to_string(i++) + "]"));
    return j;
  }
  if (auto v = n.as_floating_point()) return Json(v->get());
  if (auto v = n.as_integer()) return Json(static_cast<double>(v->get()));
  if (auto v = n.as_string()) return Json(v->get());
  if (auto v = n.as_boolean()) return Json(v->get());
  throw SpecError(field, "unsupported TOML value type");
}

const Json& need(const Json& j, const std::string& key, const std::string& field) {
  if (!j.is_object() || !j.contains(key)) throw SpecError(field.empty() ? key : field + "." + key, "missing");
  return j.at(key);
}

std::string join(const std::string& a, const std::string& b) { return a.empty() ? b : a + "." + b; }

double number(const Json& j, const std::string& field) {
  if (!j.is_number()) throw SpecError(field, "must be a number");
  double v = j.get<double>();
  if (!std::isfinite(v)) throw SpecError(field, "must be finite (got " + std::to_string(v) + ")");
  return v;
}

double number_or(const Json& parent, const std::string& key, const std::string& field, double dflt) {
  if (!parent.is_object() || !parent.contains(key)) return dflt;
  return number(parent.at(key), join(field, key));
}

std::vector<double> numbers(const Json& j, const std::string& field) {
  if (!j.is_array()) throw SpecError(field, "must be an array of numbers");
  std::vector<double> v;
  for (std::size_t i = 0; i < j.size(); ++i) v.push_back(number(j[i], field + "[" + std::to_string(i) + "]"));
  return v;
}

MPoly entry(const Json& j, const std::string& field, const std::map<std::string, MPoly>& names,
            std::size_t nvars) {
  if (j.is_number()) return MPoly::constant(nvars, number(j, field));
  if (j.is_string()) return ExprParser(j.get<std::string>(), field, names, nvars).parse();
  throw SpecError(field, "must be a number or an expression string");
}

Spec from_tree(const Json& root, const std::string& source) {
  Spec s;
  s.source = source;
  s.name = root.contains("name") && root["name"].is_string() ? root["name"].get<std::string>() : "plant";

  // uncertainty box
  const Json& unc = need(root, "uncertain", "");
  if (!unc.is_array()) throw SpecError("uncertain", "must be an array of tables");
  if (unc.empty()) throw SpecError("uncertain", "the uncertainty box is empty (no parameters)");
  for (std::size_t i = 0; i < unc.size(); ++i) {
    const std::string f = "uncertain[" + std::to_string(i) + "]";
    const Json& u = unc[i];
    Param p;
    const Json& nm = need(u, "name", f);
    if (!nm.is_string() || nm.get<std::string>().empty()) throw SpecError(f + ".name", "must be a non-empty string");
    p.name = nm.get<std::string>();
    p.lo = number(need(u, "min", f), f + ".min");
    p.hi = number(need(u, "max", f), f + ".max");
    if (p.lo > p.hi) throw SpecError(f + ".min", "inverted box: min > max for '" + p.name + "'");
    p.nominal = number_or(u, "nominal", f, p.lo);
    if (p.nominal < p.lo || p.nominal > p.hi) throw SpecError(f + ".nominal", "outside [min, max]");
    for (const auto& q : s.params) {
      if (q.name == p.name) throw SpecError(f + ".name", "duplicate parameter '" + p.name + "'");
    }
    s.params.push_back(p);
  }
  const std::size_t l = s.params.size();

  const Json& plant = need(root, "plant", "");
  std::map<std::string, MPoly> names;
  if (plant.contains("constants")) {
    const Json& cs = plant["constants"];
    if (!cs.is_object()) throw SpecError("plant.constants", "must be a table");
    for (auto it = cs.begin(); it != cs.end(); ++it) {
      MPoly v = entry(it.value(), "plant.constants." + it.key(), {}, l);
      names[it.key()] = v;
    }
  }
  for (std::size_t i = 0; i < l; ++i) {
    const auto& p = s.params[i];
    if (names.count(p.name)) throw SpecError("uncertain[" + std::to_string(i) + "].name", "clashes with a constant");
    names[p.name] = MPoly::affine_var(l, i, p.lo, p.hi - p.lo);
  }
  const Json& st = need(plant, "states", "plant");
  if (!st.is_array() || st.empty()) throw SpecError("plant.states", "must be a non-empty array of names");
  for (const auto& x : st) {
    if (!x.is_string()) throw SpecError("plant.states", "must be strings");
    s.states.push_back(x.get<std::string>());
  }
  const std::size_t n = s.states.size();
  const Json& ja = need(plant, "A", "plant");
  if (!ja.is_array() || ja.size() != n) throw SpecError("plant.A", "must have " + std::to_string(n) + " rows (one per state)");
  for (std::size_t i = 0; i < n; ++i) {
    const std::string fr = "plant.A[" + std::to_string(i) + "]";
    if (!ja[i].is_array() || ja[i].size() != n) throw SpecError(fr, "must have " + std::to_string(n) + " entries");
    std::vector<MPoly> row;
    for (std::size_t j = 0; j < n; ++j) row.push_back(entry(ja[i][j], fr + "[" + std::to_string(j) + "]", names, l));
    s.a.push_back(row);
  }
  auto vec = [&](const char* key) {
    const std::string f = std::string("plant.") + key;
    const Json& jv = need(plant, key, "plant");
    if (!jv.is_array() || jv.size() != n) throw SpecError(f, "must have " + std::to_string(n) + " entries");
    std::vector<MPoly> v;
    for (std::size_t j = 0; j < n; ++j) v.push_back(entry(jv[j], f + "[" + std::to_string(j) + "]", names, l));
    return v;
  };
  s.b = vec("b");
  s.c = vec("c");
  s.d = vec("d");

  const Json& ref = need(root, "reference", "");
  s.ref_d = numbers(need(ref, "d", "reference"), "reference.d");
  if (s.ref_d.empty()) throw SpecError("reference.d", "r = 0: the reference model needs r >= 1 coefficients");
  const std::size_t r = s.ref_d.size();
  s.ref_x0 = ref.contains("x0") ? numbers(ref["x0"], "reference.x0") : std::vector<double>(r, 0.0);
  if (s.ref_x0.size() != r) throw SpecError("reference.x0", "must have r = " + std::to_string(r) + " entries");
  s.dist_x0 = std::vector<double>(r, 0.0);
  if (root.contains("disturbance")) {
    const Json& dj = root["disturbance"];
    if (dj.contains("x0")) s.dist_x0 = numbers(dj["x0"], "disturbance.x0");
    if (s.dist_x0.size() != r) throw SpecError("disturbance.x0", "must have r = " + std::to_string(r) + " entries");
  }

  if (root.contains("target")) {
    const Json& t = root["target"];
    s.rate_hz = number_or(t, "rate_hz", "target", s.rate_hz);
    if (!(s.rate_hz > 0)) throw SpecError("target.rate_hz", "must be > 0");
    double dl = number_or(t, "delay_samples", "target", s.delay);
    if (dl != 0.0 && dl != 1.0) throw SpecError("target.delay_samples", "must be 0 or 1");
    s.delay = static_cast<int>(dl);
    s.u_limit = number_or(t, "u_limit", "target", s.u_limit);
    if (!(s.u_limit > 0)) throw SpecError("target.u_limit", "must be > 0");
  }
  if (root.contains("synthesis")) {
    const Json& y = root["synthesis"];
    s.min_decay_rate = number_or(y, "min_decay_rate", "synthesis", s.min_decay_rate);
    s.sim_duration = number_or(y, "duration_s", "synthesis", s.sim_duration);
    s.rate_margin = number_or(y, "rate_margin", "synthesis", s.rate_margin);
    if (!(s.rate_margin >= 1.0)) throw SpecError("synthesis.rate_margin", "must be >= 1");
    s.tail_window = number_or(y, "tail_window_s", "synthesis", s.tail_window);
    s.tail_error_limit = number_or(y, "tail_error_limit", "synthesis", s.tail_error_limit);
    if (!(s.min_decay_rate >= 0)) throw SpecError("synthesis.min_decay_rate", "must be >= 0");
    if (!(s.sim_duration > s.tail_window) || !(s.tail_window > 0)) throw SpecError("synthesis.duration_s", "must exceed tail_window_s > 0");
  }
  s.state_range.assign(n, 1.0);
  s.output_range = 1.0;
  if (root.contains("fixed_point")) {
    const Json& fp = root["fixed_point"];
    if (fp.contains("state_range")) s.state_range = numbers(fp["state_range"], "fixed_point.state_range");
    if (s.state_range.size() != n) throw SpecError("fixed_point.state_range", "must have n entries");
    for (std::size_t j = 0; j < n; ++j) {
      if (!(s.state_range[j] > 0)) throw SpecError("fixed_point.state_range[" + std::to_string(j) + "]", "must be > 0");
    }
    s.output_range = number_or(fp, "output_range", "fixed_point", s.output_range);
    if (!(s.output_range > 0)) throw SpecError("fixed_point.output_range", "must be > 0");
  }
  if (root.contains("paper") && root["paper"].contains("eps")) {
    s.paper_eps = numbers(root["paper"]["eps"], "paper.eps");
    if (s.paper_eps.size() != n + r) throw SpecError("paper.eps", "must have n + r entries");
    for (std::size_t i = 0; i < s.paper_eps.size(); ++i) {
      if (!(s.paper_eps[i] > 0)) throw SpecError("paper.eps[" + std::to_string(i) + "]", "must be > 0");
    }
  }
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

std::vector<double> Spec::nominal_t() const {
  std::vector<double> q;
  for (const auto& p : params) q.push_back(p.nominal);
  return to_t(q);
}

Spec parse_spec_toml(const std::string& text, const std::string& source) {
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

Spec load_spec(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw SpecError("(file)", "cannot open '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  if (path.size() >= 5 && path.substr(path.size() - 5) == ".json") {
    Json j;
    try {
      j = Json::parse(text);
    } catch (const std::exception& e) {
      throw SpecError("(file)", std::string("malformed JSON: ") + e.what());
    }
    return from_tree(j, path);
  }
  return parse_spec_toml(text, path);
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
