// The design algorithms: augmented system and A** (paper eqs. 9, 18-19), the finite-step
// positive up-augmentation chain, the interval-arithmetic Lienard-Chipart certificate, the
// sampled-data analysis (exact ZOH, delay 0/1), synthesis and the firmware header.
#pragma once

#include <complex>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "poly.hpp"
#include "spec.hpp"

namespace imptrack::design {

using Poly = std::vector<MPoly>;  // coefficients of s^N ... s^0, each a polynomial in t

// Closed-loop polynomial det(sI - A~ - b~ f) (eq. 11), f in the paper's order (f_1, f_2).
Poly closed_loop_poly(const Spec& s, const std::vector<double>& f);
// A** columns: [0] = a~ (no feedback), [1 + j] = d p / d f_j  (so A** = [a~, -Omega~]).
std::vector<Poly> a_star_star(const Spec& s);

// Positivity proof of polynomials over the unit box by interval enclosure and bisection.
struct Certificate {
  bool certified = false;
  bool budget_exhausted = false;
  long boxes = 0;
  double min_rel_lower = 0;       // min over conditions of (proven lower bound / value at centre)
  std::string weakest;            // condition attaining it
  std::vector<double> counter_t;  // if a condition is <= 0 at a point
  std::string failed_condition;
};
Certificate prove_positive(const std::vector<MPoly>& conds, const std::vector<std::string>& names,
                           const std::vector<bool>& active_dims, long max_boxes);
// Certificate of the closed loop for gains f over the whole box; adds the unstable root.
struct CtResult {
  Certificate cert;
  std::vector<double> counter_q;
  std::complex<double> counter_root;
  double max_real_part_grid = 0;  // over vertices and a grid
  std::vector<double> worst_grid_q;
};
CtResult analyze_continuous(const Spec& s, const std::vector<double>& f, long max_boxes = 200000);

// Numerical closed loop
Eigen::MatrixXd ct_closed_loop(const Spec& s, const std::vector<double>& f, const std::vector<double>& t);
Eigen::MatrixXd sd_closed_loop(const Spec& s, const std::vector<double>& f, const std::vector<double>& t,
                               double ts, int delay);
double spectral_radius(const Eigen::MatrixXd& m);
double max_real_part(const Eigen::MatrixXd& m);
// ZOH with diagonal balancing (exp(D^-1 A D) = D^-1 exp(A) D).
void zoh_balanced(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double t, Eigen::MatrixXd& ad,
                  Eigen::MatrixXd& bd);

struct SdResult {
  double rho = 0;
  std::vector<double> worst_t;
};
// Vertices + grid^l points + local refinement from the worst point.
SdResult analyze_sampled(const Spec& s, const std::vector<double>& f, double ts, int delay, int grid,
                         bool refine);
struct MinRate {
  double rate_hz = 0;  // 0 if unstable over the whole range
  bool monotone = true;
  double lo_hz = 0, hi_hz = 0;
};
MinRate min_stable_rate(const Spec& s, const std::vector<double>& f, int delay);

// The positive up-augmentation chain: for degree k = 0..N-1, the gain whose A** column has
// degree k and the sign that makes its leading coefficient positive over the box (T of
// Remark 1 is this signed permutation); degree N is a~.
struct Chain {
  std::vector<int> gain;  // gain index for degree k
  std::vector<int> sign;  // +-1
};
Chain find_chain(const Spec& s);
std::vector<double> gains_from_eps(const Chain& c, const std::vector<double>& eps);
std::vector<double> eps_from_gains(const Chain& c, const std::vector<double>& f);
struct StepInterval {
  int step = 0;                 // eps index 1..N
  double sup_grid = 0;          // grid estimate of the supremum (inf if none found)
  double cert_lo = 0, cert_hi = 0;
  bool certified = false;
  long boxes = 0;
};
// eps_k's interval with eps_1..eps_{k-1} fixed at eps[0..k-2].
std::vector<StepInterval> step_intervals(const Spec& s, const Chain& c, const std::vector<double>& eps);

// Theorem 2: zeros of c adj(sI - A) b must not be unstable roots of the reference polynomial.
struct Solvability {
  bool ok = true;
  std::string message;
};
Solvability check_theorem2(const Spec& s);

struct SimResult {
  double ise = 0, tail_max_e = 0, peak_u = 0;
  std::vector<double> peak_xc;
  double peak_e = 0;
  std::vector<double> peak_x;
};
SimResult simulate(const Spec& s, const std::vector<double>& f, const std::vector<double>& t, double ts,
                   int delay, double duration);

struct SynthResult {
  std::vector<double> f, eps;
  double objective = 0;
  int evaluations = 0;
  double seconds = 0;
  std::string log;
};
SynthResult synthesize(const Spec& s, double rate_hz, int delay);

std::vector<std::vector<double>> vertices_t(const Spec& s);

// Firmware header for gains f at the rate and delay.
std::string make_header(const Spec& s, const std::vector<double>& f, double rate_hz, int delay,
                        const std::string& provenance);

}  // namespace imptrack::design
