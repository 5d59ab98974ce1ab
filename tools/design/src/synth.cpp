// Synthesis (search inside the finite-step parameterisation) and the firmware header.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <nlopt.hpp>

#include "design.hpp"
#include "imptrack/arith_short.hpp"
#include "imptrack/model/linear.hpp"
#include "quantise.hpp"

namespace imptrack::design {

namespace {

// The objective sees the loop as built: with an [actuator] table, the plant with the spool (gains
// padded with zeros for the unmeasured spool states), so the search places the sampled-data
// poles with the valve's dynamics; the parameterisation (eps) stays the paper's. The spec's
// natural frequency is the slowest valve the design must hold for: a design stable at that one
// frequency can be unstable for a faster valve (the spool resonance meets the hydraulic mode near
// 75 Hz; measured: a design synthesized for 100 Hz alone had radius 0.9997 at 100 Hz, 1.0041 at
// 120 Hz, 1.0005 at 180 Hz and was stable again from 183.7 Hz), so stability and the margins are
// required for every spool in `loops`: the spec's, faster ones up to 16 x in steps of 2^(1/4), and
// the pure gain (the spec's own plant). The simulations (performance) use the slowest spool,
// loops[0]. With a design box larger than Q ([robustness]), `design_loops` are the same loops over
// the design box: each must be CT stable at the design box's vertices and sampled-data stable on
// its 3^l grid at the rate, with the same decay margin (a penalty above rho_req); the rate margin,
// the certificate and the performance stay on Q.
struct Objective {
  const Spec& s;
  const std::vector<Spec>& loops;
  const std::vector<Spec>& design_loops;
  double ts;
  int delay;
  double rho_req;
  std::vector<std::vector<double>> verts, grid3;
  int evals = 0;
  double t_stability = 0, t_simulation = 0;  // s spent in the two parts (timing breakdown)

  double operator()(const std::vector<double>& f_design) {
    ++evals;
    const std::vector<double> f = loop_gains(s, f_design);
    auto gains_for = [&](const Spec& lp) -> const std::vector<double>& {
      return lp.n() == s.n() ? f_design : f;
    };
    using Clock = std::chrono::steady_clock;
    const auto t0 = Clock::now();
    struct Acc {  // adds the elapsed time to one of the two parts when the evaluation returns
      double& stab;
      double& sim;
      Clock::time_point t0, t1{};
      ~Acc() {
        const auto t2 = Clock::now();
        if (t1 == Clock::time_point{}) {
          stab += std::chrono::duration<double>(t2 - t0).count();
        } else {
          stab += std::chrono::duration<double>(t1 - t0).count();
          sim += std::chrono::duration<double>(t2 - t1).count();
        }
      }
    } acc{t_stability, t_simulation, t0};
    double worst_ct = -std::numeric_limits<double>::infinity();
    for (const Spec& lp : loops) {
      for (const auto& t : verts)
        worst_ct = std::max(worst_ct, max_real_part(ct_closed_loop(lp, gains_for(lp), t)));
    }
    if (!(worst_ct < 0)) return 1e6 + std::min(1e3, worst_ct);
    // the design box: stability first (graded, so the search can move towards it)
    double worst_ct_d = -std::numeric_limits<double>::infinity(), rho_d = 0;
    for (const Spec& lp : design_loops) {
      for (const auto& t : verts)
        worst_ct_d = std::max(worst_ct_d, max_real_part(ct_closed_loop(lp, gains_for(lp), t)));
    }
    if (!(worst_ct_d < 0)) return 2e5 + std::min(1e3, worst_ct_d);
    for (const Spec& lp : design_loops) {
      for (const auto& t : grid3)
        rho_d = std::max(rho_d, spectral_radius(sd_closed_loop(lp, gains_for(lp), t, ts, delay)));
    }
    if (!(rho_d < 1.0)) return 1.5e5 + std::min(1e3, rho_d);
    double rho = 0;
    for (const Spec& lp : loops) {
      for (const auto& t : grid3)
        rho = std::max(rho, spectral_radius(sd_closed_loop(lp, gains_for(lp), t, ts, delay)));
    }
    if (!(rho < 1.0)) return 1e5 + std::min(1e3, rho);
    // rate margin: the loop must also be stable (with the decay margin) at rate / rate_margin
    double rho_m = 0;
    for (const Spec& lp : loops) {
      for (const auto& t : grid3)
        rho_m = std::max(rho_m, spectral_radius(sd_closed_loop(lp, gains_for(lp), t,
                                                               ts * s.rate_margin, delay)));
    }
    const double rho_m_req = std::exp(-s.min_decay_rate * ts * s.rate_margin);
    if (!(rho_m < 1.0)) return 1e4 + std::min(1e3, rho_m);
    acc.t1 = Clock::now();
    double ise = 0, peak_u = 0, tail = 0;
    for (const auto& t : verts) {
      const SimResult r = simulate(loops[0], gains_for(loops[0]), t, ts, delay, s.sim_duration);
      ise = std::max(ise, r.ise);
      peak_u = std::max(peak_u, r.peak_u);
      tail = std::max(tail, r.tail_max_e);
    }
    if (!std::isfinite(ise)) return 1e4;
    double j = std::log10(std::max(ise, 1e-300));
    if (rho > rho_req) j += 50.0 * (rho - rho_req) / (1.0 - rho_req);
    if (rho_m > rho_m_req) j += 50.0 * (rho_m - rho_m_req) / (1.0 - rho_m_req);
    if (rho_d > rho_req) j += 50.0 * (rho_d - rho_req) / (1.0 - rho_req);
    const double u_cap = 0.9 * s.u_limit;
    if (peak_u > u_cap) j += 20.0 * (peak_u / u_cap - 1.0);
    const double tail_cap = 0.25 * s.tail_error_limit;
    if (tail > tail_cap) j += 20.0 * (tail / tail_cap - 1.0);
    return j;
  }
};

// Gains placing the closed-loop poles at the nominal q (the polynomial is affine in f).
bool place(const Spec& s, const std::vector<Poly>& cols,
           const std::vector<std::complex<double>>& poles, std::vector<double>& f) {
  const auto tn = s.nominal_t();
  const std::size_t N = s.n() + s.r();
  Eigen::VectorXcd c = Eigen::VectorXcd::Zero(static_cast<Eigen::Index>(N + 1));
  c(0) = 1;
  for (std::size_t k = 0; k < poles.size(); ++k) {
    Eigen::VectorXcd nc = Eigen::VectorXcd::Zero(c.size());
    for (Eigen::Index i = 0; i <= static_cast<Eigen::Index>(k); ++i) {
      nc(i) += c(i);
      nc(i + 1) -= poles[k] * c(i);
    }
    c = nc;
  }
  Eigen::MatrixXd g(N, N);
  Eigen::VectorXd rhs(N);
  for (std::size_t i = 0; i < N; ++i) {
    rhs(static_cast<Eigen::Index>(i)) =
        c(static_cast<Eigen::Index>(i + 1)).real() - cols[0][i + 1].eval_mid(tn);
    for (std::size_t j = 0; j < N; ++j)
      g(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) =
          cols[j + 1][i + 1].eval_mid(tn);
  }
  for (Eigen::Index i = 0; i < g.rows(); ++i) {
    const double sc = g.row(i).cwiseAbs().maxCoeff();
    if (sc == 0) return false;
    g.row(i) /= sc;
    rhs(i) /= sc;
  }
  Eigen::FullPivLU<Eigen::MatrixXd> lu(g);
  if (!lu.isInvertible()) return false;
  const Eigen::VectorXd x = lu.solve(rhs);
  f.assign(x.data(), x.data() + x.size());
  return std::all_of(f.begin(), f.end(), [](double v) { return std::isfinite(v); });
}

}  // namespace

SynthResult synthesize(const Spec& s, double rate_hz, int delay) {
  const auto t0 = std::chrono::steady_clock::now();
  SynthResult res;
  std::ostringstream log;
  const Chain ch = find_chain(s);
  const double ts = 1.0 / rate_hz;
  std::vector<Spec> loops;
  if (s.actuator.present) {
    // the spec's damping at every frequency; the better damped ones (spool_damping_max) at every
    // other frequency
    const std::vector<double> zs = spool_dampings(s);
    for (int k = 0; k <= 16; ++k) {
      const double hz = s.actuator.natural_freq_hz * std::pow(2.0, k / 4.0);
      loops.push_back(with_spool(s, hz, zs[0]));
      for (std::size_t i = 1; i < zs.size() && k % 2 == 0; ++i)
        loops.push_back(with_spool(s, hz, zs[i]));
    }
  }
  loops.push_back(s);
  std::vector<Spec> design_loops;
  const ParamBox dbox = design_box(s);
  if (dbox != scaled_box(s, 1.0)) {
    for (const Spec& lp : loops) design_loops.push_back(with_box(lp, dbox));
  }
  Objective obj{s,  loops, design_loops, ts, delay, std::exp(-s.min_decay_rate * ts), vertices_t(s),
                {}, 0,     0.0,          0.0};
  // 3-point grid per uncertain dimension (includes the vertices)
  {
    std::vector<std::size_t> act;
    for (std::size_t i = 0; i < s.l(); ++i) {
      if (s.params[i].hi > s.params[i].lo) act.push_back(i);
    }
    std::size_t total = 1;
    for (std::size_t k = 0; k < act.size(); ++k) total *= 3;
    for (std::size_t idx = 0; idx < total; ++idx) {
      std::vector<double> t(s.l(), 0.0);
      std::size_t rem = idx;
      for (std::size_t k = 0; k < act.size(); ++k) {
        t[act[k]] = static_cast<double>(rem % 3) / 2.0;
        rem /= 3;
      }
      obj.grid3.push_back(t);
    }
  }
  const auto cols = a_star_star(s);
  // 1. deterministic start: pole placement at the nominal q over a sweep of patterns
  const PlantAt pn = plant_at(s, s.nominal_t());
  const Eigen::VectorXcd op = Eigen::EigenSolver<Eigen::MatrixXd>(pn.a, false).eigenvalues();
  std::vector<double> best_f;
  double best_j = std::numeric_limits<double>::infinity();
  for (double lambda : {0.5, 1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 30.0, 50.0, 80.0}) {
    for (double zeta : {0.0, 0.2, 0.4, 0.7}) {
      std::vector<std::complex<double>> poles;
      for (Eigen::Index i = 0; i < op.size(); ++i) {
        const std::complex<double> p = op(i);
        const double mag = std::abs(p);
        if (mag < lambda) {
          poles.emplace_back(-lambda, 0.0);
        } else if (std::abs(p.imag()) < 1e-9 * mag) {
          poles.emplace_back(-mag, 0.0);
        } else {
          const double z = std::max(zeta, -p.real() / mag);
          poles.emplace_back(-z * mag,
                             (p.imag() > 0 ? 1 : -1) * mag * std::sqrt(std::max(0.0, 1 - z * z)));
        }
      }
      for (std::size_t i = 0; i < s.r(); ++i)
        poles.emplace_back(-lambda * (1.0 + 0.25 * static_cast<double>(i)), 0.0);
      std::vector<double> f;
      if (!place(s, cols, poles, f)) continue;
      // the chain's sign pattern must hold (eps > 0)
      const auto e = eps_from_gains(ch, f);
      if (!std::all_of(e.begin(), e.end(), [](double v) { return v > 0 && std::isfinite(v); }))
        continue;
      const double j = obj(f);
      if (j < best_j) {
        best_j = j;
        best_f = f;
      }
    }
  }
  if (best_f.empty())
    throw std::runtime_error("synthesize: no admissible starting point from pole placement");
  res.start_evaluations = obj.evals;
  res.start_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  log << "start (pole placement sweep): J = " << best_j << "\n";
  // 2. Nelder-Mead (NLopt LN_NELDERMEAD) in log(eps)
  const auto e0 = eps_from_gains(ch, best_f);
  const std::size_t N = e0.size();
  std::vector<double> x(N), lb(N), ub(N);
  for (std::size_t i = 0; i < N; ++i) {
    x[i] = std::log(e0[i]);
    lb[i] = x[i] - 4.0;
    ub[i] = x[i] + 4.0;
  }
  nlopt::opt opt(nlopt::LN_NELDERMEAD, static_cast<unsigned>(N));
  opt.set_lower_bounds(lb);
  opt.set_upper_bounds(ub);
  opt.set_initial_step(std::vector<double>(N, 0.3));
  opt.set_maxeval(300);
  opt.set_ftol_abs(1e-5);
  struct Ctx {
    Objective* obj;
    const Chain* ch;
  } ctx{&obj, &ch};
  opt.set_min_objective(
      [](unsigned n, const double* xv, double*, void* data) -> double {
        auto* c = static_cast<Ctx*>(data);
        std::vector<double> e(n);
        for (unsigned i = 0; i < n; ++i) e[i] = std::exp(xv[i]);
        return (*c->obj)(gains_from_eps(*c->ch, e));
      },
      &ctx);
  double jmin = best_j;
  try {
    opt.optimize(x, jmin);
  } catch (const std::exception& ex) {
    log << "nlopt stopped: " << ex.what() << "\n";
  }
  std::vector<double> e(N);
  for (std::size_t i = 0; i < N; ++i) e[i] = std::exp(x[i]);
  res.f = gains_from_eps(ch, e);
  res.objective = obj(res.f);
  if (res.objective > best_j) {  // never worse than the start
    res.f = best_f;
    res.objective = best_j;
  }
  res.eps = eps_from_gains(ch, res.f);
  res.evaluations = obj.evals;
  res.t_stability = obj.t_stability;
  res.t_simulation = obj.t_simulation;
  log << "Nelder-Mead: J = " << res.objective << " after " << obj.evals
      << " objective evaluations\n";
  res.log = log.str();
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

// ---- header -----------------------------------------------------------------------------------
namespace {
std::string fmt_d(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  std::string s = buf;
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}
std::string fmt_f(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", static_cast<double>(static_cast<float>(v)));
  std::string s = buf;
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s + "f";
}
double pow2_ceil(double v) { return std::ldexp(1.0, static_cast<int>(std::ceil(std::log2(v)))); }
long long to_raw(double v, int frac) {
  const double sc = std::ldexp(v, frac);
  if (sc >= 2147483647.0) return 2147483647LL;
  if (sc <= -2147483648.0) return -2147483648LL;
  return std::llround(sc);  // ties away from zero, as Fixed::from_double
}
std::string raw_lit(long long r) {
  if (r == -2147483648LL) return "INT32_MIN";
  return std::to_string(r);
}
}  // namespace

std::string header_namespace(const Spec& s, double rate_hz) {
  auto ident = [](const std::string& text) {
    std::string id;
    for (char ch : text) {
      const auto u = static_cast<unsigned char>(ch);
      id += std::isalnum(u) ? static_cast<char>(std::tolower(u)) : (ch == '.' ? 'p' : '_');
    }
    return id;
  };
  char buf[64];
  if (rate_hz >= 1000.0 && std::fmod(rate_hz, 1000.0) == 0.0)
    std::snprintf(buf, sizeof buf, "%gkhz", rate_hz / 1000.0);
  else std::snprintf(buf, sizeof buf, "%ghz", rate_hz);
  std::string name = ident(s.name);
  if (name.empty() || std::isdigit(static_cast<unsigned char>(name[0]))) name = "spec_" + name;
  return name + "_" + ident(buf);
}

ControllerFixed controller_fixed(const Spec& s, const std::vector<double>& f, double rate_hz,
                                 int delay) {
  ControllerFixed cf;
  const std::size_t n = s.n(), r = s.r();
  const double ts = 1.0 / rate_hz;
  // The exact zero-order-hold compensator: the header's unquantised coefficients.
  const DiscreteCompensator ec = exact_compensator(s, f, ts);
  const Eigen::MatrixXd& phi = ec.phi;
  const Eigen::VectorXd& gam = ec.gam;
  const Eigen::RowVectorXd& cc = ec.cc;
  std::vector<double> f2(f.begin() + static_cast<long>(r), f.end());

  // ---- range analysis and scaling
  // Scales (powers of two) are chosen so that every scaled coefficient is at most 1 in magnitude
  // where a choice exists (then Q30 coefficients resolve the near-identity internal model best);
  // the value format then follows from the assumed signal ranges and the dot-product bounds.
  auto pow2_floor = [](double v) {
    return std::ldexp(1.0, static_cast<int>(std::floor(std::log2(v))));
  };
  const double su = pow2_ceil(s.u_limit);
  std::vector<double> sx(n), sc(r, 0.0);
  for (std::size_t j = 0; j < n; ++j)
    sx[j] = f2[j] != 0 ? pow2_floor(su / std::abs(f2[j])) : pow2_ceil(s.state_range[j]);
  for (std::size_t i = 0; i < r; ++i) {
    const double cci = cc(static_cast<Eigen::Index>(i));
    if (cci != 0) sc[i] = pow2_floor(su / std::abs(cci));
  }
  double sy = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < r; ++i) {
    const double gi = std::abs(gam(static_cast<Eigen::Index>(i)));
    if (sc[i] != 0 && gi != 0) sy = std::min(sy, sc[i] / gi);
  }
  sy = std::isfinite(sy) ? pow2_floor(sy) : pow2_ceil(2.0 * s.output_range);
  for (std::size_t i = 0; i < r; ++i) {
    if (sc[i] == 0) {
      const double gi = std::abs(gam(static_cast<Eigen::Index>(i)));
      sc[i] = gi != 0 ? pow2_ceil(gi * sy) : 1.0;
    }
  }
  std::vector<double> xc_sim(r, 0.0);
  const Spec loop = loop_spec(s);  // x_c peaks with the valve's dynamics when the spec has them
  const std::vector<double> f_loop = loop_gains(s, f);
  for (const auto& t : vertices_t(s)) {
    const SimResult sr = simulate(loop, f_loop, t, ts, delay, s.sim_duration);
    for (std::size_t i = 0; i < r; ++i) xc_sim[i] = std::max(xc_sim[i], sr.peak_xc[i]);
  }
  double fx = 0;
  for (std::size_t j = 0; j < n; ++j) fx += std::abs(f2[j]) * s.state_range[j];
  std::vector<double> xc_range(r);
  for (std::size_t i = 0; i < r; ++i) {
    xc_range[i] = 4.0 * xc_sim[i];
    if (i == 0) xc_range[i] = std::max(xc_range[i], s.u_limit + fx);  // bumpless enable sets x_c1
    if (!(xc_range[i] > 0)) xc_range[i] = 1.0;
  }
  // scaled coefficients
  std::vector<std::vector<double>> phis(r, std::vector<double>(r));
  std::vector<double> gams(r), ccs(r), f2s(n);
  double cmax = 0;
  for (std::size_t i = 0; i < r; ++i) {
    for (std::size_t j = 0; j < r; ++j) {
      phis[i][j] = phi(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) * sc[j] / sc[i];
      cmax = std::max(cmax, std::abs(phis[i][j]));
    }
    gams[i] = gam(static_cast<Eigen::Index>(i)) * sy / sc[i];
    ccs[i] = cc(static_cast<Eigen::Index>(i)) * sc[i] / su;
    cmax = std::max({cmax, std::abs(gams[i]), std::abs(ccs[i])});
  }
  for (std::size_t j = 0; j < n; ++j) {
    f2s[j] = f2[j] * sx[j] / su;
    cmax = std::max(cmax, std::abs(f2s[j]));
  }
  // |coef| * 2^qc < 2^31 (a coefficient of exactly 1.0 fits Q30)
  const int qc = std::min(30, 30 - std::max(0, static_cast<int>(std::ceil(std::log2(cmax)))));
  // bounds of every value and dot product in scaled units
  const double e_s = 2.0 * s.output_range / sy;
  double bsig = std::max({e_s, s.u_limit / su});
  for (std::size_t j = 0; j < n; ++j) bsig = std::max(bsig, s.state_range[j] / sx[j]);
  for (std::size_t i = 0; i < r; ++i) bsig = std::max(bsig, xc_range[i] / sc[i]);
  double bu = 0;
  for (std::size_t i = 0; i < r; ++i) bu += std::abs(ccs[i]) * xc_range[i] / sc[i];
  for (std::size_t j = 0; j < n; ++j) bu += std::abs(f2s[j]) * s.state_range[j] / sx[j];
  double bxc = 0;
  for (std::size_t i = 0; i < r; ++i) {
    double b = std::abs(gams[i]) * e_s;
    for (std::size_t j = 0; j < r; ++j) b += std::abs(phis[i][j]) * xc_range[j] / sc[j];
    bxc = std::max(bxc, b);
  }
  const double bmax = std::max({bu, bxc, bsig});
  const int qv = std::clamp(30 - static_cast<int>(std::ceil(std::log2(bmax))), 0, 30);

  cf.sx = sx;
  cf.sc = sc;
  cf.sy = sy;
  cf.su = su;
  cf.xc_sim = xc_sim;
  cf.xc_range = xc_range;
  cf.phis = phis;
  cf.gams = gams;
  cf.ccs = ccs;
  cf.f2s = f2s;
  cf.cmax = cmax;
  cf.qc = qc;
  cf.e_s = e_s;
  cf.bsig = bsig;
  cf.bu = bu;
  cf.bxc = bxc;
  cf.bmax = bmax;
  cf.qv = qv;
  return cf;
}

std::string make_header(const Spec& s, const std::vector<double>& f, double rate_hz, int delay,
                        const std::string& provenance) {
  const std::size_t n = s.n(), r = s.r();
  const double ts = 1.0 / rate_hz;
  const auto ri = static_cast<Eigen::Index>(r);
  // The exact zero-order-hold compensator: the header's unquantised coefficients.
  const DiscreteCompensator ec = exact_compensator(s, f, ts);
  const Eigen::MatrixXd& phi = ec.phi;
  const Eigen::VectorXd& gam = ec.gam;
  const Eigen::RowVectorXd& cc = ec.cc;
  std::vector<double> f2(f.begin() + static_cast<long>(r), f.end());

  // ---- range analysis and scaling (controller_fixed)
  const ControllerFixed cf = controller_fixed(s, f, rate_hz, delay);
  const std::vector<double>&sx = cf.sx, &sc = cf.sc, &xc_sim = cf.xc_sim, &xc_range = cf.xc_range;
  const double sy = cf.sy, su = cf.su, cmax = cf.cmax, e_s = cf.e_s, bsig = cf.bsig, bu = cf.bu,
               bxc = cf.bxc, bmax = cf.bmax;
  const std::vector<std::vector<double>>& phis = cf.phis;
  const std::vector<double>&gams = cf.gams, &ccs = cf.ccs, &f2s = cf.f2s;
  const int qc = cf.qc, qv = cf.qv;

  // ---- the quantised coefficient sets, back in physical units, and their analysis
  auto physical = [&](auto quant) {
    DiscreteCompensator q{Eigen::MatrixXd(ri, ri), Eigen::VectorXd(ri), Eigen::RowVectorXd(ri),
                          Eigen::RowVectorXd(static_cast<Eigen::Index>(n))};
    for (std::size_t i = 0; i < r; ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      for (std::size_t j = 0; j < r; ++j)
        q.phi(ii, static_cast<Eigen::Index>(j)) = quant(phis[i][j]) * sc[i] / sc[j];
      q.gam(ii) = quant(gams[i]) * sc[i] / sy;
      q.cc(ii) = quant(ccs[i]) * su / sc[i];
    }
    for (std::size_t j = 0; j < n; ++j)
      q.f2(static_cast<Eigen::Index>(j)) = quant(f2s[j]) * su / sx[j];
    return q;
  };
  auto q_exact = [&](double v) { return std::ldexp(static_cast<double>(to_raw(v, qc)), -qc); };
  auto q_short = [](double v) { return ShortCoef::from_double(v).to_double(); };
  const QuantisedAnalysis qa_ref = analyze_quantised(s, f, ec, ts, delay);
  const QuantisedAnalysis qa_fix = analyze_quantised(s, f, physical(q_exact), ts, delay);
  const QuantisedAnalysis qa_short = analyze_quantised(s, f, physical(q_short), ts, delay);
  // Short-coefficient range analysis: the same scaled signal ranges with the quantised
  // coefficients, plus 1/2 LSB per product with a non-zero mantissa (each is rounded).
  double bu_s = 0, bxc_s = 0, max_rest = 0;
  int worst_terms = 0;
  {
    const double lsb = std::ldexp(1.0, -qv);
    auto term = [&](double c, double range, int& terms) {
      const ShortCoef k = ShortCoef::from_double(c);
      max_rest = std::max(max_rest, std::abs(c - k.unit()));
      if (k.mant() != 0) ++terms;
      return std::abs(k.to_double()) * range;
    };
    int tu = 0;
    for (std::size_t i = 0; i < r; ++i) bu_s += term(ccs[i], xc_range[i] / sc[i], tu);
    for (std::size_t j = 0; j < n; ++j) bu_s += term(f2s[j], s.state_range[j] / sx[j], tu);
    bu_s += 0.5 * lsb * tu;
    worst_terms = tu;
    for (std::size_t i = 0; i < r; ++i) {
      int tx = 0;
      double b = term(gams[i], e_s, tx);
      for (std::size_t j = 0; j < r; ++j) b += term(phis[i][j], xc_range[j] / sc[j], tx);
      bxc_s = std::max(bxc_s, b + 0.5 * lsb * tx);
      worst_terms = std::max(worst_terms, tx);
    }
  }
  const double bmax_s = std::max({bu_s, bxc_s, bsig});
  if (!(bmax_s < std::ldexp(1.0, 31 - qv)) || !(max_rest < 0.5)) {
    throw std::runtime_error(
        "short-coefficient policy: a coefficient or dot product leaves its format");
  }

  std::ostringstream o;
  const std::string ns = header_namespace(s, rate_hz);
  o << "// firmware/include/imptrack/params/" << ns
    << ".hpp  -- GENERATED by imptrack-design, do not edit\n";
  o << "// Source: " << provenance << "\n";
  o << "// Spec '" << s.name << "': n = " << n << ", r = " << r << ", rate " << fmt_d(rate_hz)
    << " Hz, delay " << delay << " sample(s), command limit +-" << fmt_d(s.u_limit) << ".\n";
  if (s.actuator.present) {
    o << "// Plant with the servo valve's spool ([actuator]): natural frequency "
      << g6(s.actuator.natural_freq_hz) << " Hz, damping " << g6(s.actuator.damping)
      << "\n// (in the synthesis loop, the x_c ranges and `imptrack-design analyze`).\n";
  }
  o << "// Discretisation: compensator (A_c, b_c) of eq. 13 by exact zero-order hold over T = "
    << fmt_d(ts)
    << " s\n// (internal-model eigenvalues exactly exp(lambda T)); f_2 is applied unchanged.\n";
  o << "//\n// Fixed-point range analysis (assumed signal ranges, physical units):\n";
  for (std::size_t j = 0; j < n; ++j) {
    o << "//   |" << s.states[j] << "| <= " << fmt_d(s.state_range[j]) << "  (scale 2^"
      << std::ilogb(sx[j]) << ")\n";
  }
  o << "//   |y|, |y_r| <= " << fmt_d(s.output_range) << ", so |e| <= " << fmt_d(2 * s.output_range)
    << "  (scale 2^" << std::ilogb(sy) << ")\n";
  o << "//   |u| <= " << fmt_d(s.u_limit) << " after saturation (scale 2^" << std::ilogb(su)
    << ")\n";
  for (std::size_t i = 0; i < r; ++i) {
    o << "//   |x_c" << i + 1 << "| <= " << fmt_d(xc_range[i]) << "  (4 x simulated peak "
      << fmt_d(xc_sim[i])
      << (i == 0 ? "; at least u_limit + sum |f_2j| range_j for the bumpless enable" : "")
      << "; scale 2^" << std::ilogb(sc[i]) << ")\n";
  }
  o << "// Largest scaled signal " << fmt_d(bsig) << ". Largest scaled coefficient " << fmt_d(cmax)
    << " -> coefficients Q" << qc << " (range +-2^" << 31 - qc << ").\n";
  o << "// Largest dot-product bound (scaled): u_lin (before saturation) " << fmt_d(bu)
    << ", x_c update " << fmt_d(bxc) << " -> values Q" << qv << " (range +-2^" << 31 - qv
    << ", margin x" << fmt_d(std::ldexp(1.0, 31 - qv) / bmax) << ");\n";
  o << "// int64 accumulators Q" << qv + qc << " stay below 2^" << std::fixed;
  o.precision(1);
  o << std::log2(bmax) + qv + qc << " < 2^62.\n";
  o.unsetf(std::ios::fixed);
  o.precision(6);
  o << "//\n// Short-coefficient policy (imptrack/arith_short.hpp, for ARMv6-M): the same scales "
       "and value format Q"
    << qv << ";\n// each coefficient unit + 15-bit mantissa * 2^-(16 + shift) (largest |c - unit| "
    << g6(max_rest)
    << " < 0.5); every product exactly\n// rounded (1/2 LSB), int32 intermediates in range for any "
       "input; saturating int32 sums,\n// bounded by the dot-product bounds below, so nothing "
       "saturates inside these ranges.\n";
  o << "// Dot-product bounds with the quantised coefficients and up to " << worst_terms
    << " roundings: u_lin " << fmt_d(bu_s) << ", x_c update " << fmt_d(bxc_s) << "\n// < 2^"
    << 31 - qv << " (margin x" << g6(std::ldexp(1.0, 31 - qv) / bmax_s) << ").\n";
  o << "//\n// Quantised coefficients, analysed as quantised (physical units; worst over the "
       "nominal q and the "
    << vertices_t(s).size() << " vertices):\n";
  o << "//   internal model exp(lambda T): |mu| = " << g6(std::abs(qa_ref.mu_exact.back()))
    << ", arg mu = +-" << g6(std::abs(std::arg(qa_ref.mu_exact.back()))) << " rad per sample\n";
  auto report = [&](const std::string& name, const QuantisedAnalysis& qa) {
    o << "//   " << name << ": |mu| - 1 = " << g6(qa.max_radius_q - 1.0)
      << ", | |mu_q| - |mu| | <= " << g6(qa.max_radius_error)
      << ", arg error <= " << g6(qa.max_angle_error) << " rad (relative "
      << g6(qa.max_rel_freq_error) << ");\n//     steady-state |e| of the sampled sine "
      << g6(qa.steady_error) << unit_suffix(s.output_unit)
      << "; CT certificate on the quantised loop: "
      << (qa.ct.cert.certified ? "certified" : "NOT certified") << " (" << qa.ct.cert.boxes
      << " boxes); sampled-data rho " << g6(qa.sd.rho) << " (delay " << delay << ")\n";
  };
  report("exact ZOH (kDouble)", qa_ref);
  report(std::string("Q").append(std::to_string(qc)).append(" (kFixed)"), qa_fix);
  report("short (kShort)", qa_short);
  o << "#pragma once\n\n#include <cstddef>\n#include <cstdint>\n\n#include "
       "\"imptrack/arith_short.hpp\"\n#include \"imptrack/controller.hpp\"\n#include "
       "\"imptrack/fixed.hpp\"\n#include \"imptrack/scaling.hpp\"\n\n";
  o << "namespace imptrack::params::" << ns << " {\n\n";
  o << "inline constexpr std::size_t kN = " << n << ", kR = " << r << ";\n";
  o << "inline constexpr double kRateHz = " << fmt_d(rate_hz) << ";\n";
  o << "inline constexpr int kDelaySamples = " << delay << ";\n";
  o << "// Continuous-time gains, paper order (f_1,1 .. f_1,r, f_2,1 .. f_2,n).\n";
  o << "inline constexpr double kGains[" << n + r << "] = {";
  for (std::size_t i = 0; i < f.size(); ++i) o << (i ? ", " : "") << fmt_d(f[i]);
  o << "};\n\n";
  auto emit = [&](const std::string& type, const std::string& name, auto fmt) {
    o << "inline constexpr ControllerParams<" << type << ", " << type << ", " << n << ", " << r
      << "> " << name << "{\n    {";
    for (std::size_t i = 0; i < r; ++i) {
      o << (i ? ", " : "") << "{";
      for (std::size_t j = 0; j < r; ++j)
        o << (j ? ", " : "")
          << fmt(phi(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)));
      o << "}";
    }
    o << "},\n    {";
    for (std::size_t i = 0; i < r; ++i)
      o << (i ? ", " : "") << fmt(gam(static_cast<Eigen::Index>(i)));
    o << "},\n    {";
    for (std::size_t i = 0; i < r; ++i)
      o << (i ? ", " : "") << fmt(cc(static_cast<Eigen::Index>(i)));
    o << "},\n    {";
    for (std::size_t j = 0; j < n; ++j) o << (j ? ", " : "") << fmt(f2[j]);
    o << "},\n    " << fmt(-s.u_limit) << ",\n    " << fmt(s.u_limit) << "};\n\n";
  };
  o << "// Physical units.\n";
  emit("double", "kDouble", fmt_d);
  emit("float", "kFloat", fmt_f);
  o << "using FixedValue = Fixed<" << qv << ">;\nusing FixedCoef = Fixed<" << qc << ">;\n\n";
  o << "// physical = scale * scaled (powers of two).\ninline constexpr Scaling<" << n << ", " << r
    << "> kFixedScaling{\n    {";
  for (std::size_t j = 0; j < n; ++j) o << (j ? ", " : "") << fmt_d(sx[j]);
  o << "},\n    " << fmt_d(sy) << ",\n    " << fmt_d(su) << ",\n    {";
  for (std::size_t i = 0; i < r; ++i) o << (i ? ", " : "") << fmt_d(sc[i]);
  o << "}};\n\n";
  o << "// Equal to convert_params<FixedValue, FixedCoef>(kDouble, kFixedScaling).\n";
  o << "inline constexpr ControllerParams<FixedValue, FixedCoef, " << n << ", " << r
    << "> kFixed{\n    {";
  auto c = [&](double v) { return "FixedCoef::from_raw(" + raw_lit(to_raw(v, qc)) + ")"; };
  for (std::size_t i = 0; i < r; ++i) {
    o << (i ? ", " : "") << "{";
    for (std::size_t j = 0; j < r; ++j) o << (j ? ", " : "") << c(phis[i][j]);
    o << "}";
  }
  o << "},\n    {";
  for (std::size_t i = 0; i < r; ++i) o << (i ? ", " : "") << c(gams[i]);
  o << "},\n    {";
  for (std::size_t i = 0; i < r; ++i) o << (i ? ", " : "") << c(ccs[i]);
  o << "},\n    {";
  for (std::size_t j = 0; j < n; ++j) o << (j ? ", " : "") << c(f2s[j]);
  o << "},\n    FixedValue::from_raw(" << raw_lit(to_raw(-s.u_limit / su, qv))
    << "),\n    FixedValue::from_raw(" << raw_lit(to_raw(s.u_limit / su, qv)) << ")};\n\n";
  o << "// Short-coefficient policy: the same values and scaling (kFixedScaling), coefficients\n"
       "// ShortCoef::from_fields(mantissa, shift, unit); equal to convert_params<FixedValue, "
       "ShortCoef>(kDouble,\n"
       "// kFixedScaling).\n";
  o << "inline constexpr ControllerParams<FixedValue, ShortCoef, " << n << ", " << r
    << "> kShort{\n    {";
  auto sc16 = [&](double v) {
    const ShortCoef k = ShortCoef::from_double(v);
    return "ShortCoef::from_fields(" + std::to_string(k.mant()) + ", " + std::to_string(k.shift()) +
           ", " + std::to_string(k.unit()) + ")";
  };
  for (std::size_t i = 0; i < r; ++i) {
    o << (i ? ", " : "") << "{";
    for (std::size_t j = 0; j < r; ++j) o << (j ? ", " : "") << sc16(phis[i][j]);
    o << "}";
  }
  o << "},\n    {";
  for (std::size_t i = 0; i < r; ++i) o << (i ? ", " : "") << sc16(gams[i]);
  o << "},\n    {";
  for (std::size_t i = 0; i < r; ++i) o << (i ? ", " : "") << sc16(ccs[i]);
  o << "},\n    {";
  for (std::size_t j = 0; j < n; ++j) o << (j ? ", " : "") << sc16(f2s[j]);
  o << "},\n    FixedValue::from_raw(" << raw_lit(to_raw(-s.u_limit / su, qv))
    << "),\n    FixedValue::from_raw(" << raw_lit(to_raw(s.u_limit / su, qv)) << ")};\n\n";
  o << "}  // namespace imptrack::params::" << ns << "\n";
  return o.str();
}

}  // namespace imptrack::design
