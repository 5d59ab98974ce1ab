#include "poly.hpp"

#include <algorithm>

namespace imptrack::design {

MPoly MPoly::constant(std::size_t nvars, Interval c) {
  MPoly p(nvars);
  p.add_term(Exp(nvars, 0), c);
  return p;
}

MPoly MPoly::affine_var(std::size_t nvars, std::size_t i, double lo, double w) {
  MPoly p = constant(nvars, lo);
  Exp e(nvars, 0);
  e[i] = 1;
  p.add_term(e, Interval(w));
  return p;
}

bool MPoly::is_constant() const {
  for (const auto& [e, c] : terms_) {
    for (int k : e) {
      if (k != 0) return false;
    }
  }
  return true;
}

Interval MPoly::constant_term() const {
  auto it = terms_.find(Exp(nvars_, 0));
  return it == terms_.end() ? Interval(0.0) : it->second;
}

void MPoly::add_term(const Exp& e, Interval c) {
  if (c.lower() == 0.0 && c.upper() == 0.0) return;
  auto it = terms_.find(e);
  if (it == terms_.end()) {
    terms_.emplace(e, c);
  } else {
    it->second += c;
    if (it->second.lower() == 0.0 && it->second.upper() == 0.0) terms_.erase(it);
  }
}

MPoly MPoly::operator+(const MPoly& o) const {
  if (nvars_ != o.nvars_ && !terms_.empty() && !o.terms_.empty()) {
    throw std::invalid_argument("MPoly: variable count mismatch");
  }
  MPoly r = *this;
  if (r.nvars_ == 0) r.nvars_ = o.nvars_;
  for (const auto& [e, c] : o.terms_) r.add_term(e, c);
  return r;
}

MPoly MPoly::operator-() const {
  MPoly r(nvars_);
  for (const auto& [e, c] : terms_) r.terms_.emplace(e, -c);
  return r;
}

MPoly MPoly::operator-(const MPoly& o) const { return *this + (-o); }

MPoly MPoly::operator*(const MPoly& o) const {
  if (nvars_ != o.nvars_ && !terms_.empty() && !o.terms_.empty()) {
    throw std::invalid_argument("MPoly: variable count mismatch");
  }
  MPoly r(std::max(nvars_, o.nvars_));
  for (const auto& [e1, c1] : terms_) {
    for (const auto& [e2, c2] : o.terms_) {
      Exp e(e1.size());
      for (std::size_t i = 0; i < e.size(); ++i) e[i] = e1[i] + e2[i];
      r.add_term(e, c1 * c2);
    }
  }
  return r;
}

MPoly MPoly::lifted(std::size_t nvars) const {
  if (nvars < nvars_) throw std::invalid_argument("MPoly::lifted: fewer variables");
  MPoly r(nvars);
  for (const auto& [e, c] : terms_) {
    Exp e2 = e;
    e2.resize(nvars, 0);
    r.terms_.emplace(e2, c);
  }
  return r;
}

MPoly MPoly::scaled(Interval k) const {
  MPoly r(nvars_);
  for (const auto& [e, c] : terms_) r.add_term(e, c * k);
  return r;
}

Interval MPoly::eval(const std::vector<double>& t) const {
  Interval s(0.0);
  for (const auto& [e, c] : terms_) {
    Interval m = c;
    for (std::size_t i = 0; i < e.size(); ++i) {
      for (int k = 0; k < e[i]; ++k) m *= Interval(t[i]);
    }
    s += m;
  }
  return s;
}

double MPoly::eval_mid(const std::vector<double>& t) const {
  double s = 0.0;
  for (const auto& [e, c] : terms_) {
    double m = median(c);
    for (std::size_t i = 0; i < e.size(); ++i) {
      for (int k = 0; k < e[i]; ++k) m *= t[i];
    }
    s += m;
  }
  return s;
}

MPoly MPoly::substitute(const std::vector<double>& a, const std::vector<double>& w) const {
  // powers[i][k] = (a_i + w_i s_i)^k
  std::vector<std::vector<MPoly>> powers(nvars_);
  MPoly r(nvars_);
  const MPoly one = constant(nvars_, 1.0);
  for (const auto& [e, c] : terms_) {
    MPoly m = constant(nvars_, c);
    for (std::size_t i = 0; i < nvars_; ++i) {
      if (e[i] == 0) continue;
      auto& pw = powers[i];
      if (pw.empty()) pw.push_back(one);
      while (static_cast<int>(pw.size()) <= e[i]) {
        pw.push_back(pw.back() *
                     (w[i] == 0.0 ? constant(nvars_, a[i]) : affine_var(nvars_, i, a[i], w[i])));
      }
      m = m * pw[static_cast<std::size_t>(e[i])];
    }
    r += m;
  }
  return r;
}

Interval MPoly::range_unit_box() const {
  Interval s(0.0);
  const Interval unit(0.0, 1.0);
  for (const auto& [e, c] : terms_) {
    bool is_const = std::all_of(e.begin(), e.end(), [](int k) { return k == 0; });
    s += is_const ? c : c * unit;
  }
  return s;
}

}  // namespace imptrack::design
