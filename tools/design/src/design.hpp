// The design algorithms: augmented system and A** (paper eqs. 9, 18-19), the finite-step
// positive up-augmentation chain, the interval-arithmetic Lienard-Chipart certificate, the
// sampled-data analysis (exact ZOH, delay 0/1), synthesis and the firmware header.
#pragma once

#include <complex>
#include <functional>
#include <string>
#include <utility>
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

// Positivity proof of polynomials over the unit box by natural interval enclosure and bisection,
// depth first. Memory is bounded by design: at most pending_bound boxes are held at any time
// (one pending sibling per bisection level), independent of max_boxes; max_boxes bounds the
// boxes created (the root and both halves of every split), i.e. the work.
inline constexpr int kMaxSplitsPerDim = 40;  // a side is never split below 1e-12 > 2^-40
struct Certificate {
  enum class Stop { kProven, kCounterexample, kBudget, kTooSmall };
  bool certified = false;
  bool budget_exhausted =
      false;  // undecided: budget reached (kBudget) or a box too small (kTooSmall)
  Stop stop = Stop::kProven;
  long boxes = 0;                 // boxes created (counted against max_boxes)
  long max_pending = 0;           // peak number of boxes held
  long pending_bound = 0;         // 1 + kMaxSplitsPerDim * active dimensions: max_pending <= this
  double proven_fraction = 0;     // volume fraction of the box on which every condition is proven
  double min_rel_lower = 0;       // min over conditions of (proven lower bound / value at centre)
  std::string weakest;            // condition attaining it
  std::vector<double> counter_t;  // if a condition is <= 0 at a point
  std::string failed_condition;
};
const char* stop_text(Certificate::Stop s);
Certificate prove_positive(const std::vector<MPoly>& conds, const std::vector<std::string>& names,
                           const std::vector<bool>& active_dims, long max_boxes);
// Certificate of the closed loop for gains f over the whole box; adds the unstable root.
// If not certified: the prover's counterexample (a point where a condition is <= 0), or, when
// the prover stopped undecided, the worst grid point if that is unstable (counter_source "grid").
struct CtResult {
  Certificate cert;
  std::vector<double> counter_q;
  std::complex<double> counter_root;
  std::string counter_source;     // "prover", "grid" or empty (no counterexample)
  double max_real_part_grid = 0;  // over vertices and a grid
  std::vector<double> worst_grid_q;
};
inline constexpr long kCtBoxBudget = 200000;  // boxes created
CtResult analyze_continuous(const Spec& s, const std::vector<double>& f,
                            long max_boxes = kCtBoxBudget);

// Numerical closed loop
Eigen::MatrixXd ct_closed_loop(const Spec& s, const std::vector<double>& f,
                               const std::vector<double>& t);
Eigen::MatrixXd sd_closed_loop(const Spec& s, const std::vector<double>& f,
                               const std::vector<double>& t, double ts, int delay);
double spectral_radius(const Eigen::MatrixXd& m);
double max_real_part(const Eigen::MatrixXd& m);

struct SdResult {
  double rho = 0;
  std::vector<double> worst_t;
};
// Vertices + grid^l points + local refinement from the worst point.
SdResult analyze_sampled(const Spec& s, const std::vector<double>& f, double ts, int delay,
                         int grid, bool refine);
struct MinRate {
  double rate_hz = 0;  // 0 if unstable over the whole range
  bool monotone = true;
  double lo_hz = 0, hi_hz = 0;
};
MinRate min_stable_rate(const Spec& s, const std::vector<double>& f, int delay);

// The same box checks for any sampled-data loop: `loop(sp, t, ts)` is the closed-loop matrix of
// the loop over the plant of spec sp at normalised t and sample time ts (sp is the spec passed
// in, or its re-parameterisation over a scaled box in robustness_margin). The overloads above
// are these with sd_closed_loop (full-state feedback); tools/design/src/estimator.hpp builds
// the loops with an estimator.
using LoopBuilder =
    std::function<Eigen::MatrixXd(const Spec& sp, const std::vector<double>& t, double ts)>;
SdResult analyze_sampled(const Spec& s, const LoopBuilder& loop, double ts, int grid, bool refine);
MinRate min_stable_rate(const Spec& s, const LoopBuilder& loop);
// sd_closed_loop(sp, f, t, ts, delay) as a LoopBuilder.
LoopBuilder full_state_loop(const std::vector<double>& f, int delay);

// ---- the servo valve's spool ([actuator])
// -------------------------------------------------------- The plant with the spool: states [x,
// x_s, x_s'] (n + 2), x_s'' = w_n^2 (u - x_s) - 2 zeta w_n x_s' with w_n = 2 pi natural_freq_hz;
// the plant's b(q) becomes the column of x_s (unit DC gain, so a very fast spool is the paper's
// pure gain), the input enters the spool only. Names, box, reference, target and limits are those
// of s; the state ranges of the spool states are u_limit (x_s is in volts) and 2 pi natural_freq_hz
// u_limit.
Spec with_spool(const Spec& s, double natural_freq_hz, double damping);
// Gains for the spool plant: the controller measures x only, so the spool states get 0.
std::vector<double> gains_with_spool(const Spec& s, const std::vector<double>& f);
// The spec the loop is verified and synthesized on: with_spool(s, s.actuator...) if the spec has
// an [actuator] table, else s; gains for it (padded with zeros) from the n + r gains of s.
Spec loop_spec(const Spec& s);
// The dampings the design must hold for: spool_damping, and with spool_damping_max above it also
// the midpoint and spool_damping_max (empty without [actuator]).
std::vector<double> spool_dampings(const Spec& s);
std::vector<double> loop_gains(const Spec& s, const std::vector<double>& f);

struct MinSpool {
  double natural_freq_hz = 0;  // lowest stable natural frequency found (0: none stable on the scan)
  bool monotone = true;        // no stable frequency below an unstable one on the scan
  double lo_hz = 0, hi_hz = 0;       // the scanned range
  double below_hz = 0;               // the unstable frequency the bisection ended at (0 if none)
  double rho_at = 0, rho_below = 0;  // radii at natural_freq_hz and at below_hz
  int checks = 0;                    // box checks (analyze_sampled) done
};
inline constexpr double kMinSpoolScanHz = 1.0;
inline constexpr double kMaxSpoolScanHz = 1e5;
// Lowest spool natural frequency (Hz) at the given damping for which the sampled-data loop with
// the spool is stable over the box (the box check of analyze: vertices + 9^l grid + refinement):
// 10 frequencies per decade over [kMinSpoolScanHz, kMaxSpoolScanHz] (a step of 1.26: the unstable
// windows seen between two stable frequencies were 1.7 wide), then geometric bisection at the
// last unstable-to-stable transition to a relative width of 1e-3.
MinSpool min_spool_bandwidth(const Spec& s, const std::vector<double>& f, double ts, int delay,
                             double damping);

// ---- beyond the box: the design box ([robustness]) and the robustness margin ------------------
using ParamBox = std::vector<std::pair<double, double>>;  // [lo, hi] per uncertain parameter
// Q scaled by m about its centre (each side's half-width times m), clipped to the spec's
// physical_min / physical_max. m = 1 is Q itself; m = 0 its centre.
ParamBox scaled_box(const Spec& s, double m);
// The design box: scaled_box(s, s.robust.margin) extended to design_min / design_max (then
// clipped to the physical limits). Q itself for a spec without [robustness].
ParamBox design_box(const Spec& s);
// The same plant over another box: the parameters' min / max become the box's and every entry is
// re-parameterised (t_Q = a + w t_box, exact in the polynomial algebra, a and w rounded doubles),
// so all the analyses (certificate, grids, vertices) run over the new box. Nominal values stay
// (a spec over a box that does not hold them gets the nearest point of the box as nominal).
Spec with_box(const Spec& s, const ParamBox& box);
struct RobustMargin {
  double margin = 0;     // largest scale found stable (0: not even the centre point)
  double rho_at = 0;     // radius over scaled_box(margin)
  double above = 0;      // the unstable scale the bisection ended at (0 if none: capped)
  double rho_above = 0;  // radius there
  std::vector<double> worst_q_above;  // worst point of that box
  bool capped = false;  // stable up to kMaxMarginScan (or the physical limits stop the growth)
  int checks = 0;       // box checks (analyze_sampled) done
};
inline constexpr double kMaxMarginScan = 10.0;
// Largest m such that the sampled-data loop of spec s (pass loop_spec(s) for the loop as built)
// with gains f is stable over scaled_box(s, m): the box check of analyze (vertices + 9^l grid +
// refinement) at m = 1, doubling up to kMaxMarginScan (or halving down to 1/64) until stability
// changes, then bisection to a relative width of 1e-3. The boxes are nested, so stability is
// monotone in m up to the resolution of the grid check.
RobustMargin robustness_margin(const Spec& s, const std::vector<double>& f, double ts, int delay);
RobustMargin robustness_margin(const Spec& s, const LoopBuilder& loop, double ts);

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
  int step = 0;  // eps index 1..N
  // Robust components of eps_k on the log scan (edges refined by bisection; vertices + 4^l grid):
  // the robust set need not be an interval (root locus crossings). A lower end of 0 means the
  // component reaches down to the smallest eps scanned, as the theory predicts for the first.
  std::vector<std::pair<double, double>> components;
  double inf_grid = 0;  // the reported component: the one holding the given eps, else the first
  double sup_grid = 0;  // its upper end (inf if unbounded on the scan; 0 if none found)
  bool given_inside = false;  // the given eps_k is robust on the grid and in this component
  double cert_lo = 0, cert_hi = 0;
  bool certified = false;
  long boxes = 0;  // boxes created over all attempts (<= attempts * budget)
  int attempts = 0;
  long max_pending = 0;  // peak boxes held by the prover (memory), over the attempts
  std::string status;    // "certified", or why not ("not proven: box budget exhausted", ...)
};
inline constexpr long kStepBoxBudget = 5000;  // boxes created per certification attempt
inline constexpr int kStepAttempts = 4;       // attempts per step, each on a smaller interval
// eps_k's interval with eps_1..eps_{k-1} fixed at eps[0..k-2]. The certificate takes eps_k as an
// extra box variable; when every attempt fails the step is reported "not proven" (never fatal).
std::vector<StepInterval> step_intervals(const Spec& s, const Chain& c,
                                         const std::vector<double>& eps,
                                         long max_boxes_per_attempt = kStepBoxBudget);

// Theorem 2: zeros of c adj(sI - A) b must not be unstable roots of the reference polynomial.
struct Solvability {
  bool ok = true;
  std::string message;
  std::string field;  // the spec field a violation is reported against
};
Solvability check_theorem2(const Spec& s);
// The solvability conditions for the spec's classes (docs in tools/design/README.md): no mode of
// the internal model with Re >= 0 is a transmission zero of the plant at any q of the box
// (interval proof), and the augmented pair is controllable at every q (the chain certificate).
// A violation names the mode's field (e.g. "reference.modes[1]") or "plant.b".
Solvability check_solvability(const Spec& s);

struct SimResult {
  double ise = 0, tail_max_e = 0, peak_u = 0;
  std::vector<double> peak_xc;
  double peak_e = 0;
  std::vector<double> peak_x;
};
SimResult simulate(const Spec& s, const std::vector<double>& f, const std::vector<double>& t,
                   double ts, int delay, double duration);

struct SynthResult {
  std::vector<double> f, eps;
  double objective = 0;
  int evaluations = 0;
  double seconds = 0;
  // timing breakdown: the pole-placement sweep (its evaluations and time, included in the totals)
  // and, over all objective evaluations, the stability checks (CT eigenvalues at the vertices,
  // spectral radii on the 3^l grid at the rate and at rate / margin) and the vertex simulations
  int start_evaluations = 0;
  double start_seconds = 0, t_stability = 0, t_simulation = 0;
  std::string log;
};
SynthResult synthesize(const Spec& s, double rate_hz, int delay);

std::vector<std::vector<double>> vertices_t(const Spec& s);

// Namespace (and file stem) of the header: the spec name and the rate, e.g. hydraulic_1khz.
// A number as the tool's reports and messages print it (%.6g).
std::string g6(double v);

std::string header_namespace(const Spec& s, double rate_hz);
// The fixed-point scaling of the controller header (make_header's range analysis): power-of-two
// scales with physical = scale * scaled (sx per state, sy for y and y_r, su for u, sc per
// internal-model state), the scaled coefficients, the signal and dot-product bounds (scaled) and
// the formats: coefficients Q<qc>, values Q<qv>. The estimator header's fixed section runs on the
// same value format and the same sx, su (its signals are the controller's).
struct ControllerFixed {
  std::vector<double> sx, sc, xc_sim, xc_range;
  double sy = 1, su = 1;
  std::vector<std::vector<double>> phis;
  std::vector<double> gams, ccs, f2s;
  double cmax = 0, e_s = 0, bsig = 0, bu = 0, bxc = 0, bmax = 0;
  int qc = 30, qv = 0;
};
ControllerFixed controller_fixed(const Spec& s, const std::vector<double>& f, double rate_hz,
                                 int delay);
// Firmware header for gains f at the rate and delay, namespace
// imptrack::params::<header_namespace>.
std::string make_header(const Spec& s, const std::vector<double>& f, double rate_hz, int delay,
                        const std::string& provenance);

}  // namespace imptrack::design
