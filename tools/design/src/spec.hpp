// The plant spec: A(q), b(q), c(q), d(q) as expressions in named constants and uncertain
// parameters, the uncertainty box, the reference model, the target rate, delay and limits.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "poly.hpp"

namespace imptrack::design {

// A spec problem: `field` names the offending entry (e.g. "plant.A[2][1]").
class SpecError : public std::runtime_error {
 public:
  SpecError(std::string field, const std::string& msg)
      : std::runtime_error("spec field '" + field + "': " + msg), field_(std::move(field)) {}
  [[nodiscard]] const std::string& field() const { return field_; }

 private:
  std::string field_;
};

struct Param {
  std::string name;
  double lo = 0, hi = 0, nominal = 0;
};

struct Spec {
  std::string name;
  std::string source;                 // file path
  std::vector<std::string> states;    // n names
  std::vector<Param> params;          // the box Q
  // Entries as polynomials in the normalised parameters t in [0,1]^l.
  std::vector<std::vector<MPoly>> a;  // n x n
  std::vector<MPoly> b, c, d;         // n each
  std::vector<double> ref_d;          // r: s^r + d_1 s^(r-1) + ... + d_r
  std::vector<double> ref_x0;         // r
  std::vector<double> dist_x0;        // r: disturbance exosystem initial state (same class)
  double rate_hz = 1000.0;
  int delay = 1;
  double u_limit = 10.0;
  // synthesis settings
  double min_decay_rate = 0.3;  // 1/s: required sampled-data decay, rho <= exp(-sigma T)
  double rate_margin = 1.5;     // the loop must also be stable at rate / rate_margin
  double sim_duration = 60.0;   // s
  double tail_window = 10.0;    // s
  double tail_error_limit = 20e-6;
  // fixed-point range analysis: assumed |x_j| bounds and |y|, |y_r| bound
  std::vector<double> state_range;
  double output_range = 0.0;
  std::vector<double> paper_eps;  // optional: eps of the paper, Section 5

  [[nodiscard]] std::size_t n() const { return states.size(); }
  [[nodiscard]] std::size_t r() const { return ref_d.size(); }
  [[nodiscard]] std::size_t l() const { return params.size(); }
  // Normalised coordinate of a physical q, and back.
  [[nodiscard]] std::vector<double> to_t(const std::vector<double>& q) const;
  [[nodiscard]] std::vector<double> to_q(const std::vector<double>& t) const;
  [[nodiscard]] std::vector<double> nominal_t() const;
};

// Parses a TOML (.toml) or JSON (.json) spec; throws SpecError naming the field.
Spec load_spec(const std::string& path);
Spec parse_spec_toml(const std::string& text, const std::string& source);

// Numerical plant at normalised t.
struct PlantAt {
  Eigen::MatrixXd a;
  Eigen::VectorXd b, d;
  Eigen::RowVectorXd c;
};
PlantAt plant_at(const Spec& s, const std::vector<double>& t);

}  // namespace imptrack::design
