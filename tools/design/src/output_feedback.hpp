// The augmented sampled-data loop certified over the box for each way of obtaining the state:
// full-state feedback (every state measured), the tool's reduced-order observer and the filtered
// difference (estimator.hpp), with the same gains, the same plant (with the spool when the spec
// has [actuator]), rate and delay, and the same box checks as the full-state analysis.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "design.hpp"
#include "estimator.hpp"
#include "spec.hpp"

namespace imptrack::design {

struct LoopCertificate {
  std::string name;        // "full state", "reduced-order observer", "filtered difference"
  bool applicable = true;  // false: the estimator does not apply to these sensors
  std::string why_not;     // if not applicable
  Estimator est;           // as designed at the target rate (nominal plant)
  std::string rule;        // how its bandwidth / cutoff was set
  SdResult sd;             // vertices + 9^l grid + refinement, loop as built
  std::vector<double> worst_q;
  bool stable = false;    // rho < 1
  bool decay_ok = false;  // rho <= exp(-min_decay_rate T)
  RobustMargin margin;    // robustness_margin with this loop
  bool rates_done = false;
  MinRate rate0, rate1;  // min stable rate, delay 0 and 1 (the estimator redesigned per rate)
};
struct OutputFeedbackReport {
  std::vector<std::size_t> measured;
  std::vector<LoopCertificate> loops;  // full state, observer, filtered difference
  double rho_required = 0;
  bool observer_certified = false;    // the observer loop is stable with the decay margin
  bool difference_certified = false;  // the filtered difference loop, the same rule
};
OutputFeedbackReport output_feedback_analysis(const Spec& s, const std::vector<double>& f,
                                              double rate_hz, int delay, bool with_min_rate);
void print_output_feedback(std::ostream& os, const Spec& s, const OutputFeedbackReport& r);

// The firmware header of an estimator of the report (kind: the observer or the filtered
// difference; imptrack/estimator.hpp's EstimatorParams, double and float, physical units;
// namespace imptrack::params::<ns>, by default <header_namespace>_estimator), with the
// certificate of its loop in the comments, and the fixed-point coefficients (estimator_fixed) for
// the controller header of gains f at the same rate and delay. Only for a certified loop
// (r.observer_certified, r.difference_certified): otherwise throws std::logic_error, so an
// estimator that is not certified is never written.
std::string make_estimator_header(const Spec& s, const OutputFeedbackReport& r,
                                  const std::vector<double>& f, double rate_hz, int delay,
                                  const std::string& provenance,
                                  Estimator::Kind kind = Estimator::Kind::kObserver,
                                  const std::string& ns = "");

// The estimator's fixed-point scaling on the controller's (cf): its inputs and outputs are the
// controller's signals (x in sx, u in su, values Q<cf.qv>); each state w_k is bounded over any
// run from w = 0 with |y_j| within the spec's state ranges and |u| <= u_limit (the l1 norm of
// the estimator's impulse response) and scaled by the largest power of two that keeps its
// output coefficients within 1 (at most the power of two above its bound). Coefficients Q<qc>
// (every scaled coefficient below 2^(31 - qc)). The bounds checked against the value format:
// w, the estimate and advance dot products, and the controller's u_lin with the estimate's
// bounds (b_ulin: the estimate of an unmeasured state may exceed the range the controller
// header assumed). Throws std::runtime_error if the estimator is not bounded or a bound leaves
// the value format.
struct EstimatorFixed {
  std::vector<double> sx, sy, sw;  // scales: states (the controller's), measured, estimator
  double su = 1;
  std::vector<double> range_y, range_w, range_x;  // bounds (physical): inputs, w, the estimate
  Eigen::MatrixXd fe_s, ge_s, he_s, ce_s, de_s;   // scaled coefficients (unquantised)
  double cmax = 0, b_estimate = 0, b_advance = 0, b_ulin = 0, bmax = 0;
  int qc = 30, qv = 0;
  bool converged = false;
};
EstimatorFixed estimator_fixed(const Spec& s, const ControllerFixed& cf, const Estimator& e);

}  // namespace imptrack::design
