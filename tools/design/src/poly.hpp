// Multivariate polynomials with interval coefficients (Boost.Interval, outward rounding) and a
// division-free characteristic polynomial (Berkowitz/Samuelson) over any commutative ring.
//
// The uncertain parameters q_i are normalised to t_i in [0, 1] (q_i = lo_i + (hi_i - lo_i) t_i),
// so every plant entry, closed-loop coefficient and Hurwitz determinant is a polynomial in t
// whose coefficients enclose the exact value (input constants are taken as exact doubles).
#pragma once

#include <cstddef>
#include <map>
#include <stdexcept>
#include <vector>

#include <boost/numeric/interval.hpp>

namespace imptrack::design {

using Interval =
    boost::numeric::interval<double,
                             boost::numeric::interval_lib::policies<
                                 boost::numeric::interval_lib::save_state<
                                     boost::numeric::interval_lib::rounded_arith_std<double>>,
                                 boost::numeric::interval_lib::checking_base<double>>>;

class MPoly {
 public:
  using Exp = std::vector<int>;
  MPoly() = default;
  explicit MPoly(std::size_t nvars) : nvars_(nvars) {}
  static MPoly constant(std::size_t nvars, Interval c);
  static MPoly constant(std::size_t nvars, double c) { return constant(nvars, Interval(c)); }
  // lo + w * t_i
  static MPoly affine_var(std::size_t nvars, std::size_t i, double lo, double w);

  [[nodiscard]] std::size_t nvars() const { return nvars_; }
  [[nodiscard]] bool is_constant() const;
  [[nodiscard]] Interval constant_term() const;
  [[nodiscard]] bool is_zero() const { return terms_.empty(); }
  [[nodiscard]] const std::map<Exp, Interval>& terms() const { return terms_; }

  MPoly operator+(const MPoly& o) const;
  MPoly operator-(const MPoly& o) const;
  MPoly operator-() const;
  MPoly operator*(const MPoly& o) const;
  MPoly scaled(Interval k) const;
  // The same polynomial in more variables (the new ones do not appear).
  [[nodiscard]] MPoly lifted(std::size_t nvars) const;
  MPoly& operator+=(const MPoly& o) { return *this = *this + o; }

  // Interval enclosure at a point t (midpoint evaluation with rounding control).
  [[nodiscard]] Interval eval(const std::vector<double>& t) const;
  [[nodiscard]] double eval_mid(const std::vector<double>& t) const;
  // Substitutes t_i = a_i + w_i s_i (w_i may be 0).
  [[nodiscard]] MPoly substitute(const std::vector<double>& a, const std::vector<double>& w) const;
  // Rigorous enclosure over s in [0,1]^l: c_0 + sum_{alpha != 0} c_alpha [0, 1].
  [[nodiscard]] Interval range_unit_box() const;

 private:
  void add_term(const Exp& e, Interval c);
  std::size_t nvars_ = 0;
  std::map<Exp, Interval> terms_;
};

// Coefficients [1, c_1, ..., c_n] of det(sI - M) for a square matrix over a commutative ring,
// division free. `one` and `zero` are the ring's units (so MPoly knows its variable count).
template <typename T>
std::vector<T> charpoly(const std::vector<std::vector<T>>& m, const T& zero, const T& one) {
  const std::size_t n = m.size();
  std::vector<T> p{one};  // char poly of the leading 0x0 block
  for (std::size_t k = 1; k <= n; ++k) {
    // A_k = [[B, c], [r, a]] with B the leading (k-1) block.
    const std::size_t km = k - 1;
    const T& a = m[km][km];
    // m_l = r B^l c, l = 0 .. k-2
    std::vector<T> v(km, zero);  // v = B^l c
    for (std::size_t i = 0; i < km; ++i) v[i] = m[i][km];
    std::vector<T> ml;
    ml.reserve(km);
    for (std::size_t l = 0; l + 1 < k; ++l) {
      T s = zero;
      for (std::size_t i = 0; i < km; ++i) s = s + m[km][i] * v[i];
      ml.push_back(s);
      std::vector<T> nv(km, zero);
      for (std::size_t i = 0; i < km; ++i) {
        for (std::size_t j = 0; j < km; ++j) nv[i] = nv[i] + m[i][j] * v[j];
      }
      v.swap(nv);
    }
    // new p (degree k) = (s - a) p - sum_j s^(k-2-j) sum_{i<=j} p_i m_{j-i}
    std::vector<T> np(k + 1, zero);
    for (std::size_t i = 0; i < p.size(); ++i) {
      np[i] = np[i] + p[i];              // s * p
      np[i + 1] = np[i + 1] - a * p[i];  // -a p
    }
    for (std::size_t j = 0; j + 1 < k; ++j) {
      T s = zero;
      for (std::size_t i = 0; i <= j; ++i) s = s + p[i] * ml[j - i];
      np[j + 2] = np[j + 2] - s;  // coefficient of s^(k-2-j) sits at index k - (k-2-j) = j+2
    }
    p = np;
  }
  return p;
}

// Determinant via the constant term of the characteristic polynomial.
template <typename T>
T determinant(const std::vector<std::vector<T>>& m, const T& zero, const T& one) {
  const auto p = charpoly(m, zero, one);
  return (m.size() % 2 == 0) ? p.back() : zero - p.back();
}

// Lienard-Chipart conditions for a monic polynomial [1, a_1, ..., a_N]: all a_i > 0 and the
// Hurwitz determinants Delta_{N-1}, Delta_{N-3}, ... > 0. Names go to `names`.
template <typename T>
std::vector<T> lienard_chipart(const std::vector<T>& a, const T& zero, const T& one,
                               std::vector<std::string>* names = nullptr) {
  const std::size_t n = a.size() - 1;
  std::vector<T> out;
  for (std::size_t i = 1; i <= n; ++i) {
    out.push_back(a[i]);
    if (names) names->push_back("a" + std::to_string(i));
  }
  auto coef = [&](long idx) -> T {
    if (idx < 0 || idx > static_cast<long>(n)) return zero;
    return a[static_cast<std::size_t>(idx)];
  };
  for (long k = static_cast<long>(n) - 1; k >= 2; k -= 2) {
    std::vector<std::vector<T>> h(static_cast<std::size_t>(k),
                                  std::vector<T>(static_cast<std::size_t>(k), zero));
    for (long i = 0; i < k; ++i) {
      for (long j = 0; j < k; ++j) h[i][j] = coef(2 * (j + 1) - (i + 1));
    }
    out.push_back(determinant(h, zero, one));
    if (names) names->push_back("Delta" + std::to_string(k));
  }
  return out;
}

}  // namespace imptrack::design
