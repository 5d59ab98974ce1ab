// The plant spec: A(q), b(q), c(q), d(q) as expressions in named constants and uncertain
// parameters, the uncertainty box, the reference model, the target rate, delay and limits.
#pragma once

#include <complex>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "poly.hpp"

namespace imptrack::design {

// The tool's limits on a spec: beyond them an input is refused (exit 2) rather than left to
// exhaust the stack, the memory or the time. They are far above the hydraulic case (n = 3,
// r = 2, l = 3, entries of degree 3 at most).
inline constexpr int kMaxNesting = 64;          // parentheses in an expression, TOML nesting
inline constexpr int kMaxEntryDegree = 8;       // total degree of a plant entry in q
inline constexpr std::size_t kMaxStates = 10;   // n
inline constexpr std::size_t kMaxRefOrder = 6;  // r
inline constexpr std::size_t kMaxParams = 6;    // l (the analysis grids have 9^l points)
inline constexpr std::size_t kMaxSpecBytes = 1 << 20;
// Sample rates: the lower end is the larger of kMinRateHz and the reference model's Nyquist
// rate (rate_range); at kMaxRateHz a decay of 0.3 1/s is 3e-7 from the unit circle per sample.
inline constexpr double kMinRateHz = 1e-3;
inline constexpr double kMaxRateHz = 1e6;
inline constexpr double kMaxSimSteps = 2e6;  // synthesis: duration_s x rate per vertex simulation

// A spec problem: `field` names the offending entry (e.g. "plant.A[2][1]"). The message is one
// line: control characters (from the input or a parser's description) become spaces.
class SpecError : public std::runtime_error {
 public:
  SpecError(std::string field, const std::string& msg)
      : std::runtime_error(one_line("spec field '" + field + "': " + msg)),
        field_(std::move(field)) {}
  [[nodiscard]] const std::string& field() const { return field_; }

 private:
  static std::string one_line(std::string s) {
    for (char& ch : s) {
      if (static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f) ch = ' ';
    }
    return s;
  }
  std::string field_;
};

// The servo valve's spool (optional spec table [actuator]): voltage to spool position as
// x_s'' = w_n^2 (u - x_s) - 2 zeta w_n x_s', w_n = 2 pi natural_freq_hz, unit DC gain, so the
// plant's b(q) multiplies x_s instead of u. Absent, the valve is the paper's pure gain.
inline constexpr double kMaxSpoolHz = 1e5;  // far above any servo valve (tens to hundreds of Hz)
inline constexpr double kMaxSpoolDamping = 10;  // above: a first-order lag in all but name
struct Actuator {
  bool present = false;
  double natural_freq_hz = 0;  // Hz (not rad/s); the -90 degree phase frequency of the valve
  double damping = 0;
  // optional spool_damping_max (>= damping): the design must hold for every damping in
  // [damping, damping_max] (the loop is not monotone in the damping); equal to damping if absent
  double damping_max = 0;
};

// The design box ([robustness], optional): the box the synthesis must hold stability (and the
// decay margin) for, beyond the box Q on which the certificate and the performance are required.
// It is Q scaled by `margin` about its centre, extended to design_min / design_max where given,
// and clipped to physical_min / physical_max (which also clip the boxes of the robustness-margin
// search in analyze). Per parameter, in the order of Spec::params; without the table: margin 1,
// no extension, no limits (+-inf). Bounds as parsed: 1 <= margin <= kMaxRobustMargin,
// physical_min <= design_min <= min, max <= design_max <= physical_max.
inline constexpr double kMaxRobustMargin = 10.0;
struct Robustness {
  bool present = false;
  double margin = 1.0;
  std::vector<double> physical_min, physical_max;  // -inf / +inf where not given
  std::vector<double> design_min, design_max;      // +inf / -inf where not given (no extension)
};

// One factor of an exosystem polynomial: a real root, or a conjugate pair (root.imag() > 0 stands
// for both), with its multiplicity; `label` names it ("step", "sine(omega=0.2)", "root -1") and
// `field` is where the spec introduced it ("reference.modes[1]", "disturbance.d").
inline constexpr double kRootMergeTol = 1e-4;  // relative: roots of a raw d closer are one root
struct ExoFactor {
  std::complex<double> root;
  int multiplicity = 1;
  std::string label;
  std::string field;
};
// A signal class (reference or disturbance): d(s) = s^r + d_1 s^(r-1) + ... + d_r, its factors,
// and the signal as the initial state [y, y', ..., y^(r-1)](0) of its companion exosystem.
struct ExoClass {
  std::string field;  // "reference" or "disturbance"
  std::vector<double> d;
  std::vector<ExoFactor> factors;
  std::vector<double> x0;
  bool raw_d = false;  // given as coefficients (factors computed), not as modes
};

// The sensors ([sensors], optional): which plant states the firmware measures. The others are
// estimated (tools/design/src/estimator.hpp): by a reduced-order observer whose poles sit at
// observer_bandwidth_hz (0: the tool chooses, see estimator.hpp) and, for comparison, by the
// filtered difference of a measured state whose derivative the unmeasured state is (first-order
// filter at difference_cutoff_hz; 0: rate / 10). observer_channel names the measured state the
// observer corrects from (empty: the tool chooses). Without the table every state is measured
// (full-state feedback).
struct Sensors {
  bool present = false;
  std::vector<std::size_t> measured;  // indices into Spec::states, ascending, no duplicates
  double observer_bandwidth_hz = 0;
  double difference_cutoff_hz = 0;
  std::string observer_channel;  // a name from measured, or empty
};

struct Param {
  std::string name;
  double lo = 0, hi = 0, nominal = 0;
};

// " unit" for a report line after a number, or nothing when the spec states no unit.
std::string unit_suffix(const std::string& unit);

struct Spec {
  std::string name;
  std::string source;               // file path
  std::vector<std::string> states;  // n names
  // Units of the output y (so of the reference and the tracking error) and of the command u, as
  // the reports print them ("m", "rad", "V"); empty when the spec does not state them.
  std::string output_unit, input_unit;
  std::vector<Param> params;  // the box Q
  // Entries as polynomials in the normalised parameters t in [0,1]^l.
  std::vector<std::vector<MPoly>> a;  // n x n
  std::vector<MPoly> b, c, d;         // n each
  // The internal model d(s) = lcm(reference class, disturbance class), r = deg d; the reference
  // and the disturbance as initial states [y, y', ..., y^(r-1)](0) of its companion exosystem
  // (a signal of either class is a signal of the lcm).
  std::vector<double> ref_d;          // r: s^r + d_1 s^(r-1) + ... + d_r
  std::vector<double> ref_x0;         // r
  std::vector<double> dist_x0;        // r
  ExoClass ref_class, dist_class;     // as the spec gives them
  std::vector<ExoFactor> im_factors;  // the factors of ref_d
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
  Actuator actuator;              // optional: the spool dynamics ([actuator])
  Robustness robust;              // optional: the design box ([robustness])
  Sensors sensors;                // optional: the measured states ([sensors])

  [[nodiscard]] std::size_t n() const { return states.size(); }
  [[nodiscard]] std::size_t r() const { return ref_d.size(); }
  [[nodiscard]] std::size_t l() const { return params.size(); }
  // The measured states (all of them for a spec without [sensors] or one built by hand).
  [[nodiscard]] std::vector<std::size_t> measured() const;
  // Normalised coordinate of a physical q, and back.
  [[nodiscard]] std::vector<double> to_t(const std::vector<double>& q) const;
  [[nodiscard]] std::vector<double> to_q(const std::vector<double>& t) const;
  [[nodiscard]] std::vector<double> nominal_t() const;
};

// Parses a TOML (.toml) or JSON (.json) spec; throws SpecError naming the field.
Spec load_spec(const std::string& path);
Spec parse_spec_toml(const std::string& text, const std::string& source);
Spec parse_spec_json(const std::string& text, const std::string& source);

// One line: the internal model d(s) and the two classes it is the lcm of.
std::string class_summary(const Spec& s);

// The sample rates the tool accepts for spec s: (lo, hi] Hz, with the reason for lo.
struct RateRange {
  double lo = 0, hi = 0;
  std::string why_lo;
};
RateRange rate_range(const Spec& s);
// "" when rate_hz is acceptable for an analysis (and, with `synthesis`, for a synthesis:
// rate / rate_margin in range, the vertex simulations of bounded length); else why not.
std::string rate_problem(const Spec& s, double rate_hz, bool synthesis);

// Numerical plant at normalised t.
struct PlantAt {
  Eigen::MatrixXd a;
  Eigen::VectorXd b, d;
  Eigen::RowVectorXd c;
};
PlantAt plant_at(const Spec& s, const std::vector<double>& t);

}  // namespace imptrack::design
