#include "imptrack/model/plant.hpp"

#include <cmath>
#include <stdexcept>

#include "imptrack/model/linear.hpp"

namespace imptrack::model {

double SineDisturbance::at(double t) const { return offset + amplitude * std::sin(omega * t); }

DiscretePlant::DiscretePlant(const Eigen::MatrixXd& a, const Eigen::VectorXd& b,
                             const Eigen::VectorXd& d, const Eigen::RowVectorXd& c, double t_s,
                             const SineDisturbance& w)
    : c_(c), w_(w), t_s_(t_s) {
  const Eigen::Index n = a.rows();
  if (!(t_s > 0.0) || a.cols() != n || b.size() != n || d.size() != n || c.size() != n) {
    throw std::invalid_argument("DiscretePlant: bad dimensions or period");
  }
  Eigen::MatrixXd aa = Eigen::MatrixXd::Zero(n + 3, n + 3);
  aa.topLeftCorner(n, n) = a;
  aa.block(0, n, n, 1) = d * w.amplitude;  // w = amplitude z1 + offset z3
  aa.block(0, n + 2, n, 1) = d * w.offset;
  aa(n, n + 1) = w.omega;
  aa(n + 1, n) = -w.omega;
  Eigen::MatrixXd bb = Eigen::MatrixXd::Zero(n + 3, 1);
  bb.topRows(n) = b;
  const Discrete dd = zoh(aa, bb, t_s);
  phi_ = dd.ad;
  gamma_ = dd.bd.col(0);
  reset(Eigen::VectorXd::Zero(n));
}

void DiscretePlant::reset(const Eigen::VectorXd& x0) {
  x_ = x0;
  z_ = Eigen::Vector3d(0.0, 1.0, 1.0);  // sin(0), cos(0), 1
  xz_.resize(x_.size() + 3);
  next_.resize(x_.size() + 3);
  k_ = 0;
}

void DiscretePlant::step(double u) {
  const Eigen::Index n = x_.size();
  xz_.head(n) = x_;
  xz_.tail(3) = z_;
  // Product first, then the input column: the same operations in the same order as
  // phi_ * xz_ + gamma_ * u, so the trajectory is bit for bit what it was, without the
  // temporary vector that expression allocates on every step.
  next_.noalias() = phi_ * xz_;
  next_ += gamma_ * u;
  x_ = next_.head(n);
  z_ = next_.tail(3);
  ++k_;
}

double DiscretePlant::disturbance() const { return w_.amplitude * z_(0) + w_.offset * z_(2); }

}  // namespace imptrack::model
