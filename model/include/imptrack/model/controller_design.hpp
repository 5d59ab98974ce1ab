// From continuous-time gains to the firmware's discrete parameters (host only, Eigen).
//
// The compensator (A_c, b_c) of paper eq. 13 is discretised by zero-order hold, which keeps its
// eigenvalues exactly at exp(lambda_i T) of the reference model: the sampled reference and
// disturbance are then still perfectly tracked (docs/theory.md, section 4).
#pragma once

#include <cstddef>
#include <stdexcept>

#include <Eigen/Dense>

#include "imptrack/controller.hpp"
#include "imptrack/model/linear.hpp"

namespace imptrack::model {

// Gains in the paper's order: f_1 = (f_1,1 ... f_1,r), f_2 = (f_2,1 ... f_2,n).
template <std::size_t N, std::size_t R>
ControllerParams<double, double, N, R> discrete_params(const Eigen::VectorXd& d,
                                                       const Eigen::VectorXd& f1,
                                                       const Eigen::VectorXd& f2, double t_s,
                                                       double u_limit) {
  if (d.size() != static_cast<Eigen::Index>(R) || f1.size() != static_cast<Eigen::Index>(R) ||
      f2.size() != static_cast<Eigen::Index>(N)) {
    throw std::invalid_argument("discrete_params: d and f1 need R entries, f2 needs N");
  }
  const Compensator comp = compensator(d, f1);
  const Discrete dc = zoh(comp.ac, comp.bc, t_s);
  ControllerParams<double, double, N, R> p{};
  for (std::size_t i = 0; i < R; ++i) {
    const auto ii = static_cast<Eigen::Index>(i);
    for (std::size_t j = 0; j < R; ++j) p.phi[i][j] = dc.ad(ii, static_cast<Eigen::Index>(j));
    p.gamma[i] = dc.bd(ii, 0);
    p.c_c[i] = comp.cc(ii);
  }
  for (std::size_t j = 0; j < N; ++j) p.f2[j] = f2(static_cast<Eigen::Index>(j));
  p.u_min = -u_limit;
  p.u_max = u_limit;
  return p;
}

}  // namespace imptrack::model
