// Estimators of the unmeasured states and the sampled-data loop with them (estimator.hpp).
#include "estimator.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <stdexcept>
#include <utility>

#include "imptrack/model/linear.hpp"

namespace imptrack::design {

namespace {

constexpr double kTwoPi = 6.283185307179586476925;
// Observability is decided on the balanced system with normalised columns: below this ratio of
// the smallest to the largest singular value the pair counts as unobservable (structural zeros
// give 0 to rounding; the hydraulic pairs that are observable stay above 1e-6).
constexpr double kObsTol = 1e-9;

using Idx = Eigen::Index;

Idx ix(std::size_t i) { return static_cast<Idx>(i); }

bool observable(const Eigen::MatrixXd& a, const Eigen::MatrixXd& c) {
  const Idx n = a.rows();
  if (n == 0) return true;
  if (!a.allFinite() || !c.allFinite()) return false;
  const Eigen::VectorXd d = model::balance(a);
  const Eigen::MatrixXd ab = d.cwiseInverse().asDiagonal() * a * d.asDiagonal();
  Eigen::MatrixXd row = c * d.asDiagonal();
  Eigen::MatrixXd o(row.rows() * n, n);
  for (Idx k = 0; k < n; ++k) {
    o.block(k * row.rows(), 0, row.rows(), n) = row;
    row = row * ab;
  }
  for (Idx j = 0; j < n; ++j) {
    const double nj = o.col(j).norm();
    if (!(nj > 0)) return false;
    o.col(j) /= nj;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(o);
  const Eigen::VectorXd sv = svd.singularValues();
  return sv(n - 1) > kObsTol * sv(0);
}

Eigen::MatrixXd select_rows(std::size_t cols, const std::vector<std::size_t>& rows) {
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(ix(rows.size()), ix(cols));
  for (std::size_t k = 0; k < rows.size(); ++k) c(ix(k), ix(rows[k])) = 1.0;
  return c;
}

std::vector<std::size_t> complement(std::size_t n, const std::vector<std::size_t>& m) {
  std::vector<std::size_t> u;
  for (std::size_t i = 0; i < n; ++i) {
    bool in = false;
    for (std::size_t j : m) in = in || j == i;
    if (!in) u.push_back(i);
  }
  return u;
}

Eigen::MatrixXd sub(const Eigen::MatrixXd& m, const std::vector<std::size_t>& r,
                    const std::vector<std::size_t>& c) {
  Eigen::MatrixXd o(ix(r.size()), ix(c.size()));
  for (std::size_t i = 0; i < r.size(); ++i) {
    for (std::size_t j = 0; j < c.size(); ++j) o(ix(i), ix(j)) = m(ix(r[i]), ix(c[j]));
  }
  return o;
}

struct Nominal {
  Eigen::MatrixXd ad, bd;
};
Nominal nominal_discrete(const Spec& s, double ts) {
  const PlantAt p = plant_at(s, s.nominal_t());
  const model::Discrete d = model::zoh(p.a, p.b, ts);
  return {d.ad, d.bd};
}

std::string q_text(const Spec& s, const std::vector<double>& t) {
  const std::vector<double> q = s.to_q(t);
  std::string o = "(";
  for (std::size_t i = 0; i < s.l(); ++i) {
    char b[64];
    std::snprintf(b, sizeof b, "%.6g", q[i]);
    o += (i ? ", " : "") + s.params[i].name + "=" + b;
  }
  return o + ")";
}

// The box points of the observability check: nominal, vertices, 9^l grid.
std::vector<std::vector<double>> check_points(const Spec& s) {
  std::vector<std::vector<double>> pts{s.nominal_t()};
  for (const auto& t : vertices_t(s)) pts.push_back(t);
  const std::size_t l = s.l();
  std::size_t total = 1;
  for (std::size_t k = 0; k < l; ++k) total *= 9;
  for (std::size_t idx = 0; idx < total; ++idx) {
    std::vector<double> t(l);
    std::size_t rem = idx;
    for (std::size_t k = 0; k < l; ++k) {
      t[k] = static_cast<double>(rem % 9) / 8.0;
      rem /= 9;
    }
    pts.push_back(t);
  }
  return pts;
}

}  // namespace

const char* kind_name(Estimator::Kind k) {
  switch (k) {
    case Estimator::Kind::kFullState: return "full state";
    case Estimator::Kind::kObserver: return "reduced-order observer";
    case Estimator::Kind::kFilteredDifference: return "filtered difference";
  }
  return "?";
}

Solvability check_observability(const Spec& s) {
  Solvability r;
  r.field = "sensors.measured";
  const std::vector<std::size_t> m = s.measured();
  std::string names;
  for (std::size_t i : m) names += (names.empty() ? "" : ", ") + s.states[i];
  const Eigen::MatrixXd c = select_rows(s.n(), m);
  const auto pts = check_points(s);
  for (const auto& t : pts) {
    if (!observable(plant_at(s, t).a, c)) {
      r.ok = false;
      r.message = "the plant is not observable from the measured states [" + names +
                  "] at q = " + q_text(s, t) +
                  " (observability matrix of (A(q), C) rank deficient)";
      return r;
    }
  }
  r.message = "observability: (A(q), C) observable from [" + names + "] at the nominal q, the " +
              std::to_string(vertices_t(s).size()) + " vertices and the 9^l grid";
  return r;
}

Estimator full_state_estimator(const Spec& s) {
  Estimator e;
  e.kind = Estimator::Kind::kFullState;
  for (std::size_t i = 0; i < s.n(); ++i) e.measured.push_back(i);
  const Idx n = ix(s.n());
  e.fe = Eigen::MatrixXd::Zero(0, 0);
  e.ge = Eigen::MatrixXd::Zero(0, n);
  e.he = Eigen::MatrixXd::Zero(0, 1);
  e.ce = Eigen::MatrixXd::Zero(n, 0);
  e.de = Eigen::MatrixXd::Identity(n, n);
  return e;
}

std::vector<std::size_t> observer_channels(const Spec& s, double ts) {
  const std::vector<std::size_t> m = s.measured(), u = complement(s.n(), m);
  std::vector<std::size_t> ch;
  if (u.empty()) return ch;
  const Nominal nd = nominal_discrete(s, ts);
  const Eigen::MatrixXd a22 = sub(nd.ad, u, u);
  for (std::size_t j : m) {
    if (observable(a22, sub(nd.ad, {j}, u))) ch.push_back(j);
  }
  return ch;
}

Estimator design_observer(const Spec& s, double ts, double bandwidth_hz, std::size_t channel) {
  Estimator e;
  e.kind = Estimator::Kind::kObserver;
  e.measured = s.measured();
  e.unmeasured = complement(s.n(), e.measured);
  e.ts = ts;
  e.bandwidth_hz = bandwidth_hz;
  e.channel = channel;
  if (e.unmeasured.empty()) throw std::invalid_argument("observer: every state is measured");
  std::size_t pos = e.measured.size();
  for (std::size_t k = 0; k < e.measured.size(); ++k) {
    if (e.measured[k] == channel) pos = k;
  }
  if (pos == e.measured.size()) throw std::invalid_argument("observer: channel not measured");
  const Nominal nd = nominal_discrete(s, ts);
  const auto& M = e.measured;
  const auto& U = e.unmeasured;
  const Eigen::MatrixXd a11 = sub(nd.ad, M, M), a12 = sub(nd.ad, M, U), a21 = sub(nd.ad, U, M),
                        a22 = sub(nd.ad, U, U);
  const Eigen::MatrixXd b1 = sub(nd.bd, M, {0}), b2 = sub(nd.bd, U, {0});
  const Eigen::RowVectorXd c = sub(nd.ad, {channel}, U);
  const Idx mu = a22.rows();
  if (!observable(a22, c)) throw std::invalid_argument("observer: channel does not observe");
  // Ackermann for the dual pair: l = phi(A22) O^-1 e_mu, phi(z) = (z - p)^mu.
  const double p = std::exp(-kTwoPi * bandwidth_hz * ts);
  Eigen::MatrixXd o(mu, mu);
  Eigen::RowVectorXd row = c;
  for (Idx k = 0; k < mu; ++k) {
    o.row(k) = row;
    row = row * a22;
  }
  Eigen::MatrixXd phi = Eigen::MatrixXd::Identity(mu, mu);
  const Eigen::MatrixXd shifted = a22 - p * Eigen::MatrixXd::Identity(mu, mu);
  for (Idx k = 0; k < mu; ++k) phi = phi * shifted;
  Eigen::VectorXd em = Eigen::VectorXd::Zero(mu);
  em(mu - 1) = 1.0;
  const Eigen::VectorXd l = phi * o.fullPivLu().solve(em);
  Eigen::MatrixXd L = Eigen::MatrixXd::Zero(mu, ix(M.size()));
  L.col(ix(pos)) = l;
  const Eigen::MatrixXd F = a22 - L * a12;
  e.fe = F;
  e.ge = F * L + a21 - L * a11;
  e.he = b2 - L * b1;
  const Idx n = ix(s.n());
  e.ce = Eigen::MatrixXd::Zero(n, mu);
  e.de = Eigen::MatrixXd::Zero(n, ix(M.size()));
  for (std::size_t k = 0; k < M.size(); ++k) e.de(ix(M[k]), ix(k)) = 1.0;
  for (std::size_t k = 0; k < U.size(); ++k) {
    e.ce(ix(U[k]), ix(k)) = 1.0;
    e.de.row(ix(U[k])) = L.row(ix(k));
  }
  return e;
}

std::vector<std::size_t> difference_sources(const Spec& s) {
  const std::vector<std::size_t> m = s.measured(), u = complement(s.n(), m);
  std::vector<std::size_t> src;
  const auto pts = check_points(s);
  for (std::size_t j : u) {
    bool found = false;
    for (std::size_t i : m) {
      bool unit = true;
      for (const auto& t : pts) {
        const PlantAt p = plant_at(s, t);
        for (std::size_t k = 0; k < s.n() && unit; ++k)
          unit = p.a(ix(i), ix(k)) == (k == j ? 1.0 : 0.0);
        if (!unit) break;
      }
      if (unit) {
        src.push_back(i);
        found = true;
        break;
      }
    }
    if (!found) return {};
  }
  return src;
}

Estimator design_filtered_difference(const Spec& s, double ts, double cutoff_hz) {
  Estimator e;
  e.kind = Estimator::Kind::kFilteredDifference;
  e.measured = s.measured();
  e.unmeasured = complement(s.n(), e.measured);
  e.ts = ts;
  e.bandwidth_hz = cutoff_hz;
  const std::vector<std::size_t> src = difference_sources(s);
  if (e.unmeasured.empty() || src.size() != e.unmeasured.size())
    throw std::invalid_argument("filtered difference: not applicable to these sensors");
  const double a = std::exp(-kTwoPi * cutoff_hz * ts), beta = (1.0 - a) / ts;
  const Idx n = ix(s.n()), p = ix(e.measured.size()), nu = ix(e.unmeasured.size());
  // w = [x^_j[k-1], x_i[k-1]] per unmeasured state j
  e.fe = Eigen::MatrixXd::Zero(2 * nu, 2 * nu);
  e.ge = Eigen::MatrixXd::Zero(2 * nu, p);
  e.he = Eigen::MatrixXd::Zero(2 * nu, 1);
  e.ce = Eigen::MatrixXd::Zero(n, 2 * nu);
  e.de = Eigen::MatrixXd::Zero(n, p);
  for (std::size_t k = 0; k < e.measured.size(); ++k) e.de(ix(e.measured[k]), ix(k)) = 1.0;
  for (std::size_t k = 0; k < e.unmeasured.size(); ++k) {
    Idx ypos = 0;
    for (std::size_t q = 0; q < e.measured.size(); ++q) {
      if (e.measured[q] == src[k]) ypos = ix(q);
    }
    const Idx w1 = 2 * ix(k), w2 = w1 + 1, xj = ix(e.unmeasured[k]);
    e.ce(xj, w1) = a;
    e.ce(xj, w2) = -beta;
    e.de(xj, ypos) = beta;
    e.fe(w1, w1) = a;
    e.fe(w1, w2) = -beta;
    e.ge(w1, ypos) = beta;
    e.ge(w2, ypos) = 1.0;
  }
  return e;
}

Eigen::MatrixXd estimator_loop(const Spec& ls, const std::vector<double>& f, const Estimator& e,
                               const std::vector<double>& t, double ts, int delay) {
  const std::size_t r = ls.r();
  const Idx n = e.de.rows(), np = ix(ls.n()), R = ix(r), ne = e.order();
  const Idx dim = np + R + (delay ? 1 : 0) + ne;
  const PlantAt p = plant_at(ls, t);
  Eigen::VectorXd d(R), f1(R);
  for (Idx i = 0; i < R; ++i) {
    d(i) = ls.ref_d[static_cast<std::size_t>(i)];
    f1(i) = f[static_cast<std::size_t>(i)];
  }
  const model::Compensator comp = model::compensator(d, f1);
  const Eigen::MatrixXd nan =
      Eigen::MatrixXd::Constant(dim, dim, std::numeric_limits<double>::quiet_NaN());
  // the same refusal as sd_closed_loop: a discretisation that loses accuracy is not a result
  auto trustworthy = [&](const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
    Eigen::MatrixXd big = Eigen::MatrixXd::Zero(a.rows() + 1, a.rows() + 1);
    big.topLeftCorner(a.rows(), a.rows()) = a * ts;
    big.topRightCorner(a.rows(), 1) = b * ts;
    if (!std::isfinite(big.cwiseAbs().sum())) return false;
    const Eigen::VectorXd dd = model::balance(big);
    const Eigen::MatrixXd bal = dd.cwiseInverse().asDiagonal() * big * dd.asDiagonal();
    return bal.cwiseAbs().colwise().sum().maxCoeff() <= 1e6;
  };
  if (!trustworthy(p.a, p.b) || !trustworthy(comp.ac, comp.bc) || !e.fe.allFinite()) return nan;
  const model::Discrete pd = model::zoh(p.a, p.b, ts), cd = model::zoh(comp.ac, comp.bc, ts);
  Eigen::RowVectorXd f2(n);
  for (Idx j = 0; j < n; ++j) f2(j) = f[r + static_cast<std::size_t>(j)];
  std::vector<std::size_t> meas = e.measured;
  const Eigen::MatrixXd cm = select_rows(ls.n(), meas);  // y = the measured states of the plant
  const Eigen::RowVectorXd kx = f2 * e.de * cm;
  const Eigen::RowVectorXd kw = f2 * e.ce;
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(dim, dim);
  const Idx X = 0, C = np, U = np + R, W = delay ? np + R + 1 : np + R;
  m.block(C, X, R, np) = cd.bd * p.c;
  m.block(C, C, R, R) = cd.ad;
  if (delay) {
    m.block(X, X, np, np) = pd.ad;
    m.block(X, U, np, 1) = pd.bd;
    m.block(U, X, 1, np) = kx;
    m.block(U, C, 1, R) = comp.cc;
    m.block(U, W, 1, ne) = kw;
    m.block(W, X, ne, np) = e.ge * cm;
    m.block(W, W, ne, ne) = e.fe;
    m.block(W, U, ne, 1) = e.he;
  } else {
    m.block(X, X, np, np) = pd.ad + pd.bd * kx;
    m.block(X, C, np, R) = pd.bd * comp.cc;
    m.block(X, W, np, ne) = pd.bd * kw;
    m.block(W, X, ne, np) = e.ge * cm + e.he * kx;
    m.block(W, C, ne, R) = e.he * comp.cc;
    m.block(W, W, ne, ne) = e.fe + e.he * kw;
  }
  return m;
}

LoopBuilder estimated_loop(const std::vector<double>& f, int delay, EstimatorDesign design) {
  struct Cache {
    double ts = -1;
    Estimator e;
  };
  auto cache = std::make_shared<Cache>();
  return [f, delay, design = std::move(design), cache](const Spec& sp, const std::vector<double>& t,
                                                       double ts) {
    if (cache->ts != ts) {
      cache->e = design(ts);
      cache->ts = ts;
    }
    return estimator_loop(sp, f, cache->e, t, ts, delay);
  };
}

ObserverChoice choose_observer(const Spec& s, const Spec& ls, const std::vector<double>& f,
                               double ts, int delay) {
  ObserverChoice best;
  best.rho = std::numeric_limits<double>::infinity();
  std::vector<double> bws;
  if (s.sensors.observer_bandwidth_hz > 0) {
    bws.push_back(s.sensors.observer_bandwidth_hz);
  } else {
    for (double frac : kObserverBandwidths) bws.push_back(frac / ts);
  }
  bool any = false;
  for (std::size_t ch : observer_channels(s, ts)) {
    if (!s.sensors.observer_channel.empty() && s.states[ch] != s.sensors.observer_channel) continue;
    for (double bw : bws) {
      const Estimator e = design_observer(s, ts, bw, ch);
      const LoopBuilder loop = [&](const Spec& sp, const std::vector<double>& t, double h) {
        return estimator_loop(sp, f, e, t, h, delay);
      };
      const SdResult r = analyze_sampled(ls, loop, ts, 9, true);
      const RobustMargin m = r.rho < 1.0 ? robustness_margin(ls, loop, ts) : RobustMargin{};
      ++best.candidates;
      if (!any || m.margin > best.margin || (m.margin == best.margin && r.rho < best.rho)) {
        best.rho = r.rho;
        best.margin = m.margin;
        best.est = e;
        any = true;
      }
    }
  }
  if (!any && !s.sensors.observer_channel.empty())
    throw std::invalid_argument("sensors.observer_channel: " + s.sensors.observer_channel +
                                " does not observe the unmeasured states");
  if (!any) throw std::invalid_argument("observer: no measured channel observes the others");
  return best;
}

double difference_cutoff(const Spec& s, double rate_hz) {
  return s.sensors.difference_cutoff_hz > 0 ? s.sensors.difference_cutoff_hz : rate_hz / 10.0;
}

}  // namespace imptrack::design
