// A linear plant with a sinusoidal load disturbance, integrated exactly between samples.
//
// The disturbance w(t) = offset + amplitude sin(omega t) is produced by an exosystem
// z = [sin(omega t), cos(omega t), 1] (z1' = omega z2, z2' = -omega z1, z3' = 0), appended to
// the plant state. With the command held over each period (zero-order hold), one step of
// [x; z] is the exact matrix exponential of the augmented system: no integration error beyond
// double rounding. Host only (Eigen).
#pragma once

#include <Eigen/Dense>

namespace imptrack::model {

struct SineDisturbance {
  double amplitude = 1000.0;  // N; our default, the paper's disturbance figure is lost
  double omega = 0.2;         // rad/s
  double offset = 0.0;        // N
  [[nodiscard]] double at(double t) const;
};

class DiscretePlant {
 public:
  // a (n x n), b (n), d (n) disturbance input, c (1 x n); period t_s > 0.
  DiscretePlant(const Eigen::MatrixXd& a, const Eigen::VectorXd& b, const Eigen::VectorXd& d,
                const Eigen::RowVectorXd& c, double t_s, const SineDisturbance& w);

  // Advances one period with the command u held constant.
  void step(double u);
  void reset(const Eigen::VectorXd& x0);

  [[nodiscard]] const Eigen::VectorXd& x() const { return x_; }
  [[nodiscard]] double y() const { return c_.dot(x_); }
  [[nodiscard]] double time() const { return static_cast<double>(k_) * t_s_; }
  [[nodiscard]] double disturbance() const;
  [[nodiscard]] long steps() const { return k_; }
  [[nodiscard]] double period() const { return t_s_; }
  // The discrete matrices of the augmented [x; z] system, for analysis and tests.
  [[nodiscard]] const Eigen::MatrixXd& phi() const { return phi_; }
  [[nodiscard]] const Eigen::VectorXd& gamma() const { return gamma_; }

 private:
  Eigen::MatrixXd phi_;    // exp of [[A, D w_row], [0, S]] T
  Eigen::VectorXd gamma_;  // ZOH input column
  Eigen::RowVectorXd c_;
  Eigen::VectorXd x_;     // plant state
  Eigen::VectorXd z_;     // exosystem state
  Eigen::VectorXd xz_;    // scratch [x; z]
  Eigen::VectorXd next_;  // scratch: the next [x; z], so a step allocates nothing
  SineDisturbance w_;
  double t_s_;
  long k_ = 0;
};

}  // namespace imptrack::model
