// Analysis of the controller with its coefficients AS QUANTISED for a fixed-point build: where
// the internal model's eigenvalues go, what that does to asymptotic tracking of the sampled
// reference, and the continuous-time certificate and the sampled-data check re-run on the
// quantised coefficients.
#pragma once

#include <complex>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "design.hpp"
#include "spec.hpp"

namespace imptrack::design {

// A compensator in physical units: x_c[k+1] = phi x_c + gam e, v = cc x_c, u = v + f2 x.
struct DiscreteCompensator {
  Eigen::MatrixXd phi;
  Eigen::VectorXd gam;
  Eigen::RowVectorXd cc;
  Eigen::RowVectorXd f2;
};

// The exact ZOH compensator of gains f (the unquantised reference).
DiscreteCompensator exact_compensator(const Spec& s, const std::vector<double>& f, double ts);

struct QuantisedAnalysis {
  // Internal-model eigenvalues: mu_q of phi_q against mu = exp(lambda T) of the exact ZOH.
  std::vector<std::complex<double>> mu_exact, mu_q;
  double max_radius_error = 0;    // max | |mu_q| - |mu| |
  double max_radius_q = 0;        // max |mu_q| (> 1: the quantised internal model grows)
  double max_angle_error = 0;     // rad per step, max | arg mu_q - arg mu | (matched by sign)
  double max_rel_freq_error = 0;  // max_angle_error / |arg mu| (largest |arg mu|)
  // Sinusoidal steady state of the linear loop (plant ZOH, delay, reference and disturbance
  // exosystems of the spec) with the quantised compensator: amplitude of e, worst over the
  // nominal q and the vertices, and where.
  double steady_error = 0;
  std::vector<double> steady_error_worst_q;
  // Continuous-time equivalent (A_q = log(phi_q) / T, b_q with zoh(A_q, b_q) = (phi_q, gam_q)):
  // its reference polynomial and compensator gains, and the certificate over the box.
  std::vector<double> ref_d_q, f_q;
  double reconstruction_error = 0;  // max |zoh(A_q, b_q) - (phi_q, gam_q)| relative to |phi_q|
  CtResult ct;
  // Sampled-data spectral radius over vertices, a 5^l grid and local refinement.
  SdResult sd;
  double sd_direct_rho = 0;  // the same at sd.worst_t, built directly from phi_q and gam_q
};

QuantisedAnalysis analyze_quantised(const Spec& s, const std::vector<double>& f,
                                    const DiscreteCompensator& q, double ts, int delay);

// Spectral radius of the sampled-data loop with compensator q at normalised t.
double sd_radius(const Spec& s, const DiscreteCompensator& q, const std::vector<double>& t,
                 double ts, int delay);

}  // namespace imptrack::design
