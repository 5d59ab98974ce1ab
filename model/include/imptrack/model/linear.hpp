// Exact discretisation of linear time-invariant systems (host only, Eigen).
#pragma once

#include <Eigen/Dense>

namespace imptrack::model {

struct Discrete {
  Eigen::MatrixXd ad;  // exp(A T)
  Eigen::MatrixXd bd;  // int_0^T exp(A s) ds B
};

// Power-of-two diagonal balancing (Parlett and Reinsch, LAPACK dgebal without permutation):
// returns d such that D^-1 M D (D = diag(d)) has balanced row and column norms. The similarity is
// exact in floating point. Used by expm; also for eigenvalues of badly scaled matrices.
[[nodiscard]] Eigen::VectorXd balance(const Eigen::MatrixXd& m);

// Matrix exponential with power-of-two diagonal balancing ahead of Eigen's scaling and squaring
// (Pade approximant): accurate for matrices whose entries span many orders of magnitude.
[[nodiscard]] Eigen::MatrixXd expm(const Eigen::MatrixXd& m);

// Zero-order hold of (A, B) over T: the exponential of the block matrix [[A, B], [0, 0]] T,
// whose top blocks are exp(A T) and int_0^T exp(A s) ds B (Van Loan). Uses Eigen's
// unsupported MatrixFunctions through expm above.
[[nodiscard]] Discrete zoh(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double t);

// Companion-form matrices of the reference model with characteristic polynomial
// s^r + d_1 s^(r-1) + ... + d_r (paper eq. 2): A_r has ones on the superdiagonal and
// -d_r ... -d_1 in the last row.
[[nodiscard]] Eigen::MatrixXd reference_matrix(const Eigen::VectorXd& d);

// The compensator of paper eq. 13 (with the Section 4.2 typo corrected, docs/conventions.md):
// A_c has -d in its first column and ones on the superdiagonal; b_c = [f_1,r ... f_1,1]^T;
// c_c = [1 0 ... 0].
struct Compensator {
  Eigen::MatrixXd ac;
  Eigen::VectorXd bc;
  Eigen::RowVectorXd cc;
};
[[nodiscard]] Compensator compensator(const Eigen::VectorXd& d, const Eigen::VectorXd& f1);

}  // namespace imptrack::model
