#include "imptrack/model/linear.hpp"

#include <cmath>
#include <stdexcept>

#include <unsupported/Eigen/MatrixFunctions>

namespace imptrack::model {

// Diagonal balancing by powers of two (Parlett and Reinsch, as in LAPACK's dgebal without
// permutation): returns d with D^-1 M D of balanced row and column norms. The hydraulic model's
// entries span 1e-3 to 1e10, and an unbalanced scaling-and-squaring exponential loses up to
// six digits on it; powers of two make the similarity transform exact.
Eigen::VectorXd balance(const Eigen::MatrixXd& m) {
  const Eigen::Index n = m.rows();
  Eigen::VectorXd d = Eigen::VectorXd::Ones(n);
  Eigen::MatrixXd b = m;
  bool converged = false;
  for (int iter = 0; iter < 100 && !converged; ++iter) {
    converged = true;
    for (Eigen::Index i = 0; i < n; ++i) {
      double c = 0.0, r = 0.0;
      for (Eigen::Index j = 0; j < n; ++j) {
        if (j == i) continue;
        c += std::abs(b(j, i));
        r += std::abs(b(i, j));
      }
      // A zero or non-finite row/column sum cannot be balanced (with an infinite sum the halving
      // and doubling below would never end); its scaling is left as it is.
      if (c == 0.0 || r == 0.0 || !std::isfinite(c) || !std::isfinite(r)) continue;
      double f = 1.0;
      const double s = c + r;
      while (c < r / 2.0) {
        c *= 2.0;
        r /= 2.0;
        f *= 2.0;
      }
      while (c >= r * 2.0) {
        c /= 2.0;
        r *= 2.0;
        f /= 2.0;
      }
      if ((c + r) < 0.95 * s) {
        converged = false;
        d(i) *= f;
        b.row(i) /= f;
        b.col(i) *= f;
      }
    }
  }
  return d;
}

Eigen::MatrixXd expm(const Eigen::MatrixXd& m) {
  const Eigen::VectorXd d = balance(m);
  // M = D B D^-1 with B = D^-1 M D, so exp(M) = D exp(B) D^-1.
  const Eigen::MatrixXd b = d.cwiseInverse().asDiagonal() * m * d.asDiagonal();
  const Eigen::MatrixXd eb = b.exp();
  return d.asDiagonal() * eb * d.cwiseInverse().asDiagonal();
}

Discrete zoh(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double t) {
  const Eigen::Index n = a.rows();
  const Eigen::Index m = b.cols();
  if (a.cols() != n || b.rows() != n) throw std::invalid_argument("zoh: dimension mismatch");
  Eigen::MatrixXd big = Eigen::MatrixXd::Zero(n + m, n + m);
  big.topLeftCorner(n, n) = a * t;
  big.topRightCorner(n, m) = b * t;
  const Eigen::MatrixXd e = expm(big);
  return Discrete{e.topLeftCorner(n, n), e.topRightCorner(n, m)};
}

Eigen::MatrixXd reference_matrix(const Eigen::VectorXd& d) {
  const Eigen::Index r = d.size();
  Eigen::MatrixXd ar = Eigen::MatrixXd::Zero(r, r);
  for (Eigen::Index i = 0; i + 1 < r; ++i) ar(i, i + 1) = 1.0;
  for (Eigen::Index j = 0; j < r; ++j) ar(r - 1, j) = -d(r - 1 - j);
  return ar;
}

Compensator compensator(const Eigen::VectorXd& d, const Eigen::VectorXd& f1) {
  const Eigen::Index r = d.size();
  if (f1.size() != r) throw std::invalid_argument("compensator: f1 must have r entries");
  Compensator c{Eigen::MatrixXd::Zero(r, r), Eigen::VectorXd(r), Eigen::RowVectorXd::Zero(r)};
  for (Eigen::Index i = 0; i < r; ++i) {
    c.ac(i, 0) = -d(i);
    if (i + 1 < r) c.ac(i, i + 1) = 1.0;
    c.bc(i) = f1(r - 1 - i);  // b_c = [f_1,r, ..., f_1,1]
  }
  c.cc(0) = 1.0;
  return c;
}

}  // namespace imptrack::model
