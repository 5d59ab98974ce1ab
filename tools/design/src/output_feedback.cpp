// The loop with each estimator, side by side (output_feedback.hpp).
#include "output_feedback.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace imptrack::design {

namespace {

std::string q_str(const Spec& s, const std::vector<double>& q) {
  std::string o = "(";
  for (std::size_t i = 0; i < s.l() && i < q.size(); ++i)
    o += (i ? ", " : "") + s.params[i].name + "=" + g6(q[i]);
  return o + ")";
}

void certify(LoopCertificate& c, const Spec& ls, const std::vector<double>& f, double rate_hz,
             int delay, bool with_min_rate, const EstimatorDesign& design, double rho_req) {
  const double ts = 1.0 / rate_hz;
  c.est = design(ts);
  const LoopBuilder loop = estimated_loop(f, delay, design);
  c.sd = analyze_sampled(ls, loop, ts, 9, true);
  c.worst_q = ls.to_q(c.sd.worst_t);
  c.stable = std::isfinite(c.sd.rho) && c.sd.rho < 1.0;
  c.decay_ok = c.stable && c.sd.rho <= rho_req;
  c.margin = robustness_margin(ls, loop, ts);
  if (with_min_rate) {
    c.rate0 = min_stable_rate(ls, estimated_loop(f, 0, design));
    c.rate1 = min_stable_rate(ls, estimated_loop(f, 1, design));
    c.rates_done = true;
  }
}

}  // namespace

OutputFeedbackReport output_feedback_analysis(const Spec& s, const std::vector<double>& f,
                                              double rate_hz, int delay, bool with_min_rate) {
  OutputFeedbackReport r;
  r.measured = s.measured();
  r.rho_required = std::exp(-s.min_decay_rate / rate_hz);
  const Spec ls = loop_spec(s);
  const double ts = 1.0 / rate_hz;

  LoopCertificate full;
  full.name = kind_name(Estimator::Kind::kFullState);
  full.rule = "every state measured";
  certify(
      full, ls, f, rate_hz, delay, with_min_rate, [s](double) { return full_state_estimator(s); },
      r.rho_required);
  r.loops.push_back(std::move(full));

  LoopCertificate obs;
  obs.name = kind_name(Estimator::Kind::kObserver);
  const std::vector<std::size_t> channels = observer_channels(s, ts);
  if (r.measured.size() == s.n()) {
    obs.applicable = false;
    obs.why_not = "every state is measured";
  } else if (channels.empty()) {
    obs.applicable = false;
    obs.why_not = "no single measured channel observes the unmeasured states";
  } else {
    const ObserverChoice oc = choose_observer(s, ls, f, ts, delay);
    const double bw = oc.est.bandwidth_hz;
    const std::size_t ch = oc.est.channel;
    const bool bw_given = s.sensors.observer_bandwidth_hz > 0;
    const bool ch_given = !s.sensors.observer_channel.empty();
    if (bw_given && ch_given) {
      obs.rule = "poles at sensors.observer_bandwidth_hz = " + g6(bw) +
                 " Hz, correction from sensors.observer_channel = " + s.states[ch];
    } else if (bw_given) {
      obs.rule = "poles at sensors.observer_bandwidth_hz = " + g6(bw) + " Hz; channel " +
                 s.states[ch] + " chosen by the tool (largest robustness margin among " +
                 std::to_string(oc.candidates) + " channels)";
    } else {
      obs.rule = "poles at " + g6(bw) + " Hz, correction from " + s.states[ch] +
                 (ch_given ? " (sensors.observer_channel)" : "") +
                 ", chosen by the tool: largest robustness margin among " +
                 std::to_string(oc.candidates) + " candidates (" +
                 (ch_given ? "" : "measured channels x ") + "bandwidths rate x {0.005 .. 0.3})";
    }
    certify(
        obs, ls, f, rate_hz, delay, with_min_rate,
        [s, bw, ch](double h) { return design_observer(s, h, bw, ch); }, r.rho_required);
    r.observer_certified = obs.decay_ok;
  }
  r.loops.push_back(std::move(obs));

  LoopCertificate dif;
  dif.name = kind_name(Estimator::Kind::kFilteredDifference);
  if (r.measured.size() == s.n()) {
    dif.applicable = false;
    dif.why_not = "every state is measured";
  } else if (difference_sources(s).empty()) {
    dif.applicable = false;
    dif.why_not = "an unmeasured state is not the derivative of a measured one";
  } else {
    const double fc = difference_cutoff(s, rate_hz);
    dif.rule = "first-order filter at " + g6(fc) + " Hz (" +
               (s.sensors.difference_cutoff_hz > 0 ? "sensors.difference_cutoff_hz"
                                                   : "default rate / 10") +
               ")";
    certify(
        dif, ls, f, rate_hz, delay, with_min_rate,
        [s, fc](double h) { return design_filtered_difference(s, h, fc); }, r.rho_required);
    r.difference_certified = dif.decay_ok;
  }
  r.loops.push_back(std::move(dif));
  return r;
}

void print_output_feedback(std::ostream& os, const Spec& s, const OutputFeedbackReport& r) {
  std::string names;
  for (std::size_t i : r.measured) names += (names.empty() ? "" : ", ") + s.states[i];
  os << "output feedback (measured: " << names << "; estimators on the nominal q; loop as built"
     << (s.actuator.present ? ", with the spool" : "") << "; rho required <= " << g6(r.rho_required)
     << "):\n";
  for (const LoopCertificate& c : r.loops) {
    os << "  " << c.name << ": ";
    if (!c.applicable) {
      os << "not applicable (" << c.why_not << ")\n";
      continue;
    }
    os << c.rule << "\n    max spectral radius "
       << (std::isfinite(c.sd.rho) ? g6(c.sd.rho) : std::string("not computable"))
       << " (vertices + 9^l grid + refinement) at " << q_str(s, c.worst_q) << " -> "
       << (c.stable ? (c.decay_ok ? "stable" : "stable, decay margin NOT met") : "UNSTABLE")
       << "\n    robustness margin " << g6(c.margin.margin) << (c.margin.capped ? " or more" : "");
    if (c.margin.above > 0)
      os << " (unstable at " << g6(c.margin.above) << ", rho " << g6(c.margin.rho_above) << " at "
         << q_str(s, c.margin.worst_q_above) << ")";
    os << "\n";
    if (c.rates_done) {
      auto rate = [](const MinRate& m) {
        return (m.rate_hz > 0 ? g6(m.rate_hz) + " Hz" : "none up to " + g6(m.hi_hz) + " Hz") +
               (m.monotone ? "" : " (NOT monotone)");
      };
      os << "    min stable rate: delay 0 " << rate(c.rate0) << ", delay 1 " << rate(c.rate1)
         << "\n";
    }
  }
  os << "  observer loop certified (stable with the decay margin over Q): "
     << (r.observer_certified ? "YES" : "NO") << "\n";
  if (r.loops.size() > 2 && r.loops[2].applicable)
    os << "  filtered difference loop certified (stable with the decay margin over Q): "
       << (r.difference_certified ? "YES" : "NO") << "\n";
}

namespace {

double pow2_ceil_e(double v) { return std::ldexp(1.0, static_cast<int>(std::ceil(std::log2(v)))); }
long long raw_of(double v, int frac) {  // as Fixed::from_double: saturating, ties away from 0
  const double sc = std::ldexp(v, frac);
  if (sc >= 2147483647.0) return 2147483647LL;
  if (sc <= -2147483648.0) return -2147483648LL;
  return std::llround(sc);
}

}  // namespace

EstimatorFixed estimator_fixed(const Spec& s, const ControllerFixed& cf, const Estimator& e) {
  EstimatorFixed x;
  const Eigen::Index n = e.de.rows(), p = e.de.cols(), m = e.order();
  x.sx = cf.sx;
  x.su = cf.su;
  x.qv = cf.qv;
  for (Eigen::Index j = 0; j < p; ++j) {
    const std::size_t k = e.measured[static_cast<std::size_t>(j)];
    x.sy.push_back(cf.sx[k]);
    x.range_y.push_back(s.state_range[k]);
  }
  // |w| over any run from w = 0 with |y_j| <= range_y and |u| <= u_limit: the l1 norm of the
  // impulse response, sum_k |F^k| (|G| range_y + |h| u_limit) (elementwise), to convergence.
  Eigen::VectorXd drive = e.he.cwiseAbs() * s.u_limit;
  for (Eigen::Index j = 0; j < p; ++j)
    drive += e.ge.col(j).cwiseAbs() * x.range_y[static_cast<std::size_t>(j)];
  Eigen::VectorXd bound = Eigen::VectorXd::Zero(m);
  Eigen::MatrixXd fk = Eigen::MatrixXd::Identity(m, m);
  x.converged = false;
  for (int k = 0; k < 2000000; ++k) {
    const Eigen::VectorXd term = fk.cwiseAbs() * drive;
    bound += term;
    if (term.maxCoeff() <= 1e-12 * bound.maxCoeff()) {
      x.converged = true;
      break;
    }
    fk = fk * e.fe;
  }
  if (!x.converged || !bound.allFinite())
    throw std::runtime_error("estimator fixed point: the estimator state is not bounded");
  // Scale of w_k: the largest power of two that keeps its output coefficients |ce_s| <= 1 (as
  // the controller's scales keep its coefficients within 1 where a choice exists), at most the
  // power of two above its bound; the value format's range is checked below.
  for (Eigen::Index k = 0; k < m; ++k) {
    x.range_w.push_back(bound(k));
    double sw = bound(k) > 0 ? pow2_ceil_e(bound(k)) : 1.0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double c = std::abs(e.ce(i, k));
      if (c > 0)
        sw = std::min(sw, std::ldexp(1.0, static_cast<int>(std::floor(
                                              std::log2(cf.sx[static_cast<std::size_t>(i)] / c)))));
    }
    x.sw.push_back(sw);
  }
  // scaled coefficients and bounds (scaled units)
  auto ys = [&](Eigen::Index j) { return x.sy[static_cast<std::size_t>(j)]; };
  auto ws = [&](Eigen::Index i) { return x.sw[static_cast<std::size_t>(i)]; };
  auto xs = [&](Eigen::Index i) { return x.sx[static_cast<std::size_t>(i)]; };
  x.fe_s = e.fe;
  x.ge_s = e.ge;
  x.he_s = e.he;
  x.ce_s = e.ce;
  x.de_s = e.de;
  for (Eigen::Index i = 0; i < m; ++i) {
    for (Eigen::Index k = 0; k < m; ++k) x.fe_s(i, k) = e.fe(i, k) * ws(k) / ws(i);
    for (Eigen::Index j = 0; j < p; ++j) x.ge_s(i, j) = e.ge(i, j) * ys(j) / ws(i);
    x.he_s(i, 0) = e.he(i, 0) * x.su / ws(i);
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index k = 0; k < m; ++k) x.ce_s(i, k) = e.ce(i, k) * ws(k) / xs(i);
    for (Eigen::Index j = 0; j < p; ++j) x.de_s(i, j) = e.de(i, j) * ys(j) / xs(i);
  }
  x.cmax = std::max({x.fe_s.cwiseAbs().maxCoeff(), x.ge_s.cwiseAbs().maxCoeff(),
                     x.he_s.cwiseAbs().maxCoeff(), x.ce_s.cwiseAbs().maxCoeff(),
                     x.de_s.cwiseAbs().maxCoeff()});
  x.qc = std::min(30, 30 - std::max(0, static_cast<int>(std::ceil(std::log2(x.cmax)))));
  Eigen::VectorXd wb(m), yb(p);
  for (Eigen::Index i = 0; i < m; ++i) wb(i) = x.range_w[static_cast<std::size_t>(i)] / ws(i);
  for (Eigen::Index j = 0; j < p; ++j) yb(j) = x.range_y[static_cast<std::size_t>(j)] / ys(j);
  const double ub = s.u_limit / x.su;
  const Eigen::VectorXd adv =
      x.fe_s.cwiseAbs() * wb + x.ge_s.cwiseAbs() * yb + x.he_s.cwiseAbs() * ub;
  const Eigen::VectorXd est = x.ce_s.cwiseAbs() * wb + x.de_s.cwiseAbs() * yb;
  x.b_advance = adv.maxCoeff();
  x.b_estimate = est.maxCoeff();
  for (Eigen::Index i = 0; i < n; ++i) x.range_x.push_back(est(i) * xs(i));
  // the controller's u_lin bound with the estimate's ranges in place of the assumed ones
  x.b_ulin = cf.bu;
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto si = static_cast<std::size_t>(i);
    x.b_ulin += std::abs(cf.f2s[si]) *
                (std::max(x.range_x[si], s.state_range[si]) - s.state_range[si]) / x.sx[si];
  }
  x.bmax = std::max({x.b_advance, x.b_estimate, x.b_ulin, wb.maxCoeff(), yb.maxCoeff(), ub});
  if (!(x.bmax < std::ldexp(1.0, 31 - x.qv)))
    throw std::runtime_error(
        "estimator fixed point: a signal or dot product leaves the controller's value format Q" +
        std::to_string(x.qv));
  return x;
}

std::string make_estimator_header(const Spec& s, const OutputFeedbackReport& r,
                                  const std::vector<double>& f, double rate_hz, int delay,
                                  const std::string& provenance, Estimator::Kind kind,
                                  const std::string& ns_given) {
  const bool dif = kind == Estimator::Kind::kFilteredDifference;
  if (!dif && kind != Estimator::Kind::kObserver)
    throw std::logic_error("estimator header: only the observer or the filtered difference");
  const std::size_t row = dif ? 2 : 1;
  if (!(dif ? r.difference_certified : r.observer_certified) || r.loops.size() <= row ||
      !r.loops[row].applicable)
    throw std::logic_error(std::string("the ") + (dif ? "filtered difference" : "observer") +
                           " loop is not certified: no estimator header");
  const LoopCertificate& c = r.loops[row];
  const Estimator& e = c.est;
  const std::string ns = ns_given.empty() ? header_namespace(s, rate_hz) + "_estimator" : ns_given;
  const Eigen::Index n = e.de.rows(), p = e.de.cols(), m = e.order();
  auto lit = [](double v, bool fl) {
    char b[64];
    if (fl) std::snprintf(b, sizeof b, "%.9gf", static_cast<double>(static_cast<float>(v)));
    else std::snprintf(b, sizeof b, "%.17g", v);
    std::string o = b;
    if (!fl && o.find_first_of(".eEn") == std::string::npos) o += ".0";
    if (fl && o.find_first_of(".eEn") == std::string::npos) o.insert(o.size() - 1, ".0");
    return o;
  };
  auto mat = [&](const Eigen::MatrixXd& a, bool fl) {
    std::string o = "{";
    for (Eigen::Index i = 0; i < a.rows(); ++i) {
      o += i ? ", {" : "{";
      for (Eigen::Index j = 0; j < a.cols(); ++j) o += (j ? ", " : "") + lit(a(i, j), fl);
      o += "}";
    }
    return o + "}";
  };
  auto vec = [&](const Eigen::MatrixXd& a, bool fl) {
    std::string o = "{";
    for (Eigen::Index i = 0; i < a.rows(); ++i) o += (i ? ", " : "") + lit(a(i, 0), fl);
    return o + "}";
  };
  std::string meas, unmeas, idx;
  for (std::size_t i : e.measured) {
    meas += (meas.empty() ? "" : ", ") + s.states[i];
    idx += (idx.empty() ? "" : ", ") + std::to_string(i);
  }
  for (std::size_t i : e.unmeasured) unmeas += (unmeas.empty() ? "" : ", ") + s.states[i];
  std::ostringstream o;
  o << "// firmware/include/imptrack/params/" << ns
    << ".hpp  -- GENERATED by imptrack-design, do not edit\n"
    << "// Source: " << provenance << "\n";
  if (dif) {
    std::string from;
    const std::vector<std::size_t> src = difference_sources(s);
    for (std::size_t k = 0; k < e.unmeasured.size() && k < src.size(); ++k)
      from += std::string(k ? ", " : "") + s.states[e.unmeasured[k]] + "^ from " + s.states[src[k]];
    o << "// Filtered difference of [" << unmeas << "] from the measured [" << meas << "] (" << from
      << "):\n//   x_j^[k] = a x_j^[k-1] + (1 - a) (x_i[k] - x_i[k-1]) / T, a = exp(-2 pi "
      << g6(e.bandwidth_hz) << " Hz T), T = 1 / " << g6(rate_hz) << " Hz: " << c.rule
      << ";\n//   w = [x_j^[k-1], x_i[k-1]] per estimated state; no plant model (h_e = 0).\n";
  } else {
    o << "// Reduced-order observer of [" << unmeas << "] from the measured [" << meas
      << "] and the applied command, on the nominal plant";
    std::vector<double> qn;
    for (const auto& prm : s.params) qn.push_back(prm.nominal);
    o << " " << q_str(s, qn) << ", exact ZOH at " << g6(rate_hz) << " Hz;\n// poles of its error "
      << "dynamics at exp(-2 pi " << g6(e.bandwidth_hz) << " Hz T), correction from "
      << s.states[e.channel] << " (" << c.rule << ").\n";
  }
  o << "// Feed u_applied = the command the valve holds over the sample (with a delay of " << delay
    << " sample(s): " << (delay ? "the command computed at the previous sample" : "this sample's")
    << ").\n// Certified loop (plant(q)" << (s.actuator.present ? " with the spool" : "")
    << " + this " << (dif ? "filter" : "observer")
    << " + the controller's gains + delay, over the box Q):\n"
    << "//   max spectral radius " << g6(c.sd.rho) << " (required <= " << g6(r.rho_required)
    << ") at " << q_str(s, c.worst_q) << " (vertices + 9^l grid + refinement)\n"
    << "//   robustness margin " << g6(c.margin.margin) << (c.margin.capped ? " or more" : "")
    << "\n";
  // the fixed-point section: on the scaling of the controller header of gains f
  const ControllerFixed cf = controller_fixed(s, f, rate_hz, delay);
  const EstimatorFixed fx = estimator_fixed(s, cf, e);
  auto d17 = [&](double v) { return lit(v, false); };
  o << "//\n// Fixed point: the controller header's value format Q" << fx.qv
    << " and its state and command scales (the estimate\n// is the controller's input). The "
       "estimator states: bounded over any run from w = 0 with |y_j| within\n// the assumed "
       "state ranges and |u| <= "
    << d17(s.u_limit)
    << " (l1 norm of the impulse response), scaled to keep their output\n// coefficients "
       "within 1:\n";
  for (Eigen::Index i = 0; i < m; ++i)
    o << "//   |w" << i + 1 << "| <= " << d17(fx.range_w[static_cast<std::size_t>(i)])
      << "  (scale 2^" << std::ilogb(fx.sw[static_cast<std::size_t>(i)]) << ")\n";
  for (Eigen::Index i = 0; i < n; ++i)
    o << "//   |" << s.states[static_cast<std::size_t>(i)]
      << "^| <= " << d17(fx.range_x[static_cast<std::size_t>(i)]) << "  (assumed range "
      << d17(s.state_range[static_cast<std::size_t>(i)]) << ", scale 2^"
      << std::ilogb(fx.sx[static_cast<std::size_t>(i)]) << ")\n";
  o << "// Largest scaled coefficient " << d17(fx.cmax) << " -> coefficients Q" << fx.qc
    << ". Largest dot-product bound (scaled): estimate " << d17(fx.b_estimate) << ", advance "
    << d17(fx.b_advance) << ",\n// the controller's u_lin with the estimate's ranges "
    << d17(fx.b_ulin) << " (assumed ranges: " << d17(cf.bu) << ") < 2^" << 31 - fx.qv
    << " (margin x" << g6(std::ldexp(1.0, 31 - fx.qv) / fx.bmax) << ").\n"
    << "#pragma once\n\n#include <cstddef>\n\n#include \"imptrack/estimator.hpp\"\n#include "
       "\"imptrack/fixed.hpp\"\n\n"
    << "namespace imptrack::params::" << ns << " {\n\n"
    << "inline constexpr std::size_t kN = " << n << ", kP = " << p << ", kM = " << m << ";\n"
    << "inline constexpr std::size_t kMeasured[kP] = {" << idx << "};  // indices of " << meas
    << "\ninline constexpr double kRateHz = " << lit(rate_hz, false) << ";\n"
    << "inline constexpr int kDelaySamples = " << delay << ";\n\n// Physical units.\n";
  for (const bool fl : {false, true}) {
    o << "inline constexpr EstimatorParams<" << (fl ? "float" : "double") << ", " << n << ", " << p
      << ", " << m << "> " << (fl ? "kFloat" : "kDouble") << "{\n    " << mat(e.fe, fl) << ",\n    "
      << mat(e.ge, fl) << ",\n    " << vec(e.he, fl) << ",\n    " << mat(e.ce, fl) << ",\n    "
      << mat(e.de, fl) << "};\n";
  }
  o << "\nusing FixedValue = Fixed<" << fx.qv
    << ">;  // the controller header's\nusing FixedCoef = Fixed<" << fx.qc
    << ">;\n\n// physical = scale * scaled (powers of two): x and u as the controller "
       "header's kFixedScaling.\ninline constexpr EstimatorScaling<"
    << n << ", " << p << ", " << m << "> kFixedScaling{\n    {";
  for (Eigen::Index i = 0; i < n; ++i)
    o << (i ? ", " : "") << d17(fx.sx[static_cast<std::size_t>(i)]);
  o << "},\n    {";
  for (Eigen::Index j = 0; j < p; ++j)
    o << (j ? ", " : "") << d17(fx.sy[static_cast<std::size_t>(j)]);
  o << "},\n    " << d17(fx.su) << ",\n    {";
  for (Eigen::Index i = 0; i < m; ++i)
    o << (i ? ", " : "") << d17(fx.sw[static_cast<std::size_t>(i)]);
  o << "}};\n\n// Equal to convert_estimator_params<FixedCoef>(kDouble, kFixedScaling).\n"
    << "inline constexpr EstimatorParams<FixedCoef, " << n << ", " << p << ", " << m
    << "> kFixed{\n    ";
  auto rmat = [&](const Eigen::MatrixXd& a, bool as_vec) {
    std::string t = "{";
    for (Eigen::Index i = 0; i < a.rows(); ++i) {
      if (!as_vec) t += i ? ", {" : "{";
      else if (i) t += ", ";
      for (Eigen::Index j = 0; j < a.cols(); ++j)
        t += (j ? ", " : "") + std::string("FixedCoef::from_raw(") +
             std::to_string(raw_of(a(i, j), fx.qc)) + ")";
      if (!as_vec) t += "}";
    }
    return t + "}";
  };
  o << rmat(fx.fe_s, false) << ",\n    " << rmat(fx.ge_s, false) << ",\n    " << rmat(fx.he_s, true)
    << ",\n    " << rmat(fx.ce_s, false) << ",\n    " << rmat(fx.de_s, false) << "};\n";
  o << "\n}  // namespace imptrack::params::" << ns << "\n";
  return o.str();
}

}  // namespace imptrack::design
