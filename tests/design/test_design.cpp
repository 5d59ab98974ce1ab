// Tests of the design tool core and of the generated firmware header (label: design).
#include <cmath>
#include <complex>
#include <random>

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "design.hpp"
#include "imptrack/model/controller_design.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/linear.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"
#include "imptrack/scaling.hpp"
#include "spec.hpp"

using namespace imptrack;
using namespace imptrack::design;

namespace {

const Spec& spec() {
  static const Spec s = load_spec(IMPTRACK_SPEC);
  return s;
}

const std::vector<double> kPaperGains{-1428.57, -714.286, -357.143, -17.1429, -8.57143e-6};

// Independent path: the sil model's plant and compensator, plain Eigen eigenvalues.
Eigen::MatrixXd ct_loop(const model::Q& q, const std::vector<double>& f) {
  const model::StateSpace p = model::hydraulic_model(q);
  Eigen::VectorXd d(2), f1(2);
  d << 0.0, 0.04;
  f1 << f[0], f[1];
  const model::Compensator c = model::compensator(d, f1);
  Eigen::RowVector3d f2(f[2], f[3], f[4]);
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(5, 5);
  m.topLeftCorner(3, 3) = p.a + p.b * f2;
  m.topRightCorner(3, 2) = p.b * c.cc;
  m.bottomLeftCorner(2, 3) = c.bc * p.c;
  m.bottomRightCorner(2, 2) = c.ac;
  return m;
}

double max_re(const Eigen::MatrixXd& m) {
  return Eigen::EigenSolver<Eigen::MatrixXd>(m, false).eigenvalues().real().maxCoeff();
}

}  // namespace

TEST(Paper, GainsFromEpsReproduced) {
  const Chain ch = find_chain(spec());
  const auto f = gains_from_eps(ch, spec().paper_eps);
  ASSERT_EQ(f.size(), 5u);
  for (std::size_t i = 0; i < 5; ++i) EXPECT_NEAR(f[i], kPaperGains[i], 5e-6 * std::abs(kPaperGains[i])) << i;
}

TEST(Paper, EpsIntervalsContainPaperValues) {
  const Chain ch = find_chain(spec());
  const auto iv = step_intervals(spec(), ch, spec().paper_eps);
  ASSERT_EQ(iv.size(), 5u);
  for (std::size_t k = 0; k < 5; ++k) {
    EXPECT_GT(iv[k].sup_grid, spec().paper_eps[k]) << "step " << k + 2;
    EXPECT_TRUE(iv[k].certified) << "step " << k + 2;
    EXPECT_LE(iv[k].cert_lo, spec().paper_eps[k]);
    EXPECT_GE(iv[k].cert_hi, spec().paper_eps[k]);
  }
}

TEST(Certificate, PaperGainsCertified) {
  const CtResult r = analyze_continuous(spec(), kPaperGains);
  EXPECT_TRUE(r.cert.certified);
  EXPECT_GT(r.cert.boxes, 0);
  EXPECT_LT(r.max_real_part_grid, 0.0);
}

TEST(Certificate, FlippedF11UncertifiedWithRealCounterexample) {
  auto f = kPaperGains;
  f[0] = -f[0];
  const CtResult r = analyze_continuous(spec(), f);
  EXPECT_FALSE(r.cert.certified);
  ASSERT_EQ(r.counter_q.size(), 3u);
  EXPECT_GT(r.counter_root.real(), 0.0);
  const model::Q q{r.counter_q[0], r.counter_q[1], r.counter_q[2]};
  EXPECT_TRUE(model::QBox{}.contains(q));
  EXPECT_GT(max_re(ct_loop(q, f)), 0.0);  // independently unstable
}

TEST(Certificate, ClosedLoopPolynomialMatchesPaperEq25) {
  // The interval closed-loop polynomial encloses the paper's eq. 25 coefficients at any q.
  const std::vector<double> t{0.3, 0.7, 0.2};
  const Poly p = closed_loop_poly(spec(), kPaperGains);
  const auto q = spec().to_q(t);
  const double q1 = q[0], q2 = q[1], q3 = q[2];
  const double V = 468.0 / 1e6, A = 633.0 / 1e6, b = 1000, m = 12, ku = 0.0406e-3, d1 = 0, d2 = 0.04;
  const double f11 = kPaperGains[0], f12 = kPaperGains[1], f21 = kPaperGains[2], f22 = kPaperGains[3],
               f23 = kPaperGains[4];
  const double w = q2 - f23 * ku * q3, mV = m * V;
  const double g[6] = {
      1.0,
      d1 + (4 * m * q1 * w + b * V) / mV,
      (4 * A * A * q1 - 4 * A * f22 * ku * q1 * q3 + 4 * b * q1 * w + 4 * d1 * m * q1 * w + b * d1 * V + d2 * m * V) / mV,
      (4 * A * A * d1 * q1 - 4 * A * (f21 + d1 * f22) * ku * q1 * q3 + 4 * d2 * m * q1 * w + b * (4 * d1 * q1 * w + d2 * V)) / mV,
      (4 * q1 * (b * d2 * w + A * A * d2 - A * (f12 + d1 * f21 + d2 * f22) * ku * q3)) / mV,
      -4 * A * (f11 + d2 * f21) * ku * q1 * q3 / mV};
  for (int i = 0; i < 6; ++i) {
    const Interval enc = p[static_cast<std::size_t>(i)].eval(t);
    EXPECT_NEAR(median(enc), g[i], 1e-10 * std::abs(g[i])) << i;
  }
}

TEST(Sampled, PaperGainsUnstableAt1kHzStableAt10kHz) {
  EXPECT_GT(analyze_sampled(spec(), kPaperGains, 1e-3, 1, 3, false).rho, 1.0);
  const double rho10k = analyze_sampled(spec(), kPaperGains, 1e-4, 0, 5, true).rho;
  EXPECT_LT(rho10k, 1.0);
  EXPECT_GT(rho10k, 0.999);
}

TEST(Discretisation, ZohMatchesSeriesExpansion) {
  const model::StateSpace p = model::hydraulic_model(model::kQMax);
  const double t = 1e-3;
  Eigen::MatrixXd ad, bd;
  zoh_balanced(p.a, p.b, t, ad, bd);
  // exp(A T) = sum (A T)^k / k!, int_0^T exp(A s) ds B = sum A^k T^(k+1) / (k+1)! B
  Eigen::MatrixXd term = Eigen::MatrixXd::Identity(3, 3), e = term;
  Eigen::MatrixXd iterm = Eigen::MatrixXd::Identity(3, 3) * t, ie = iterm;
  for (int k = 1; k < 80; ++k) {
    term = term * p.a * t / k;
    e += term;
    iterm = iterm * p.a * t / (k + 1);
    ie += iterm;
  }
  const Eigen::VectorXd bs = ie * p.b;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(ad(i, j), e(i, j), 1e-9 * std::max(1.0, std::abs(e(i, j)))) << i << "," << j;
    }
    EXPECT_NEAR(bd(i, 0), bs(i), 1e-9 * std::max(1e-12, std::abs(bs(i)))) << i;
  }
  // internal model: the ZOH compensator keeps its eigenvalues at exp(+-j 0.2 T)
  const auto& k = params::hydraulic_1khz::kDouble;
  Eigen::Matrix2d phi;
  phi << k.phi[0][0], k.phi[0][1], k.phi[1][0], k.phi[1][1];
  const Eigen::Vector2cd ev = Eigen::EigenSolver<Eigen::Matrix2d>(phi, false).eigenvalues();
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(std::abs(ev(i)), 1.0, 1e-12);
    EXPECT_NEAR(std::abs(std::arg(ev(i))), 0.2 * 1e-3, 1e-12);
  }
}

TEST(Header, SynthesizedDesignStableAt1000RandomQ) {
  namespace h = params::hydraulic_1khz;
  ASSERT_EQ(h::kRateHz, 1000.0);
  ASSERT_EQ(h::kDelaySamples, 1);
  const std::vector<double> f(std::begin(h::kGains), std::end(h::kGains));
  const double ts = 1.0 / h::kRateHz;
  std::mt19937_64 rng(20260101);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const model::QBox box{};
  double worst = 0, worst_ct = -1e300;
  for (int i = 0; i < 1000; ++i) {
    const model::Q q{box.lo.beta + (box.hi.beta - box.lo.beta) * u01(rng),
                     box.lo.ktp + (box.hi.ktp - box.lo.ktp) * u01(rng),
                     box.lo.kf + (box.hi.kf - box.lo.kf) * u01(rng)};
    const model::StateSpace p = model::hydraulic_model(q);
    const model::Discrete pd = model::zoh(p.a, p.b, ts);
    // state [x (3), x_c (2), u_prev]: the command computed at k is applied at k + 1
    Eigen::MatrixXd m = Eigen::MatrixXd::Zero(6, 6);
    m.topLeftCorner(3, 3) = pd.ad;
    m.block(0, 5, 3, 1) = pd.bd;
    for (int a = 0; a < 2; ++a) {
      for (int b = 0; b < 2; ++b) m(3 + a, 3 + b) = h::kDouble.phi[a][b];
      for (int j = 0; j < 3; ++j) m(3 + a, j) = h::kDouble.gamma[a] * p.c(j);
      m(5, 3 + a) = h::kDouble.c_c[a];
    }
    for (int j = 0; j < 3; ++j) m(5, j) = h::kDouble.f2[j];
    const double rho = Eigen::EigenSolver<Eigen::MatrixXd>(m, false).eigenvalues().cwiseAbs().maxCoeff();
    worst = std::max(worst, rho);
    worst_ct = std::max(worst_ct, max_re(ct_loop(q, f)));
  }
  EXPECT_LT(worst, 1.0);
  EXPECT_LT(worst_ct, 0.0);
}

TEST(Header, FixedEqualsConvertParams) {
  namespace h = params::hydraulic_1khz;
  constexpr auto conv = convert_params<h::FixedValue, h::FixedCoef>(h::kDouble, h::kFixedScaling);
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) EXPECT_EQ(conv.phi[i][j].raw(), h::kFixed.phi[i][j].raw());
    EXPECT_EQ(conv.gamma[i].raw(), h::kFixed.gamma[i].raw());
    EXPECT_EQ(conv.c_c[i].raw(), h::kFixed.c_c[i].raw());
  }
  for (int j = 0; j < 3; ++j) EXPECT_EQ(conv.f2[j].raw(), h::kFixed.f2[j].raw());
  EXPECT_EQ(conv.u_min.raw(), h::kFixed.u_min.raw());
  EXPECT_EQ(conv.u_max.raw(), h::kFixed.u_max.raw());
  using CF = Controller<h::FixedValue, h::FixedCoef, 3, 2>;
  using CD = Controller<double, double, 3, 2>;
  CF c;
  EXPECT_EQ(CF::create(h::kFixed, c), Status::kOk);
  CD cd;
  EXPECT_EQ(CD::create(h::kDouble, cd), Status::kOk);
}

TEST(Solvability, Theorem2ViolationDetected) {
  // Plant with a zero at s = 0 (c adj(sI - A) b = s) and a step reference (pole at 0).
  const std::string bad = R"(
[plant]
states = ["x1", "x2"]
A = [["0", "1"], ["-2*k", "-3"]]
b = [0, 1]
c = [0, 1]
d = [0, 1]
[[uncertain]]
name = "k"
min = 1
max = 2
[reference]
d = [0.0]
)";
  const Spec s = parse_spec_toml(bad, "inline");
  EXPECT_FALSE(check_theorem2(s).ok);
  EXPECT_TRUE(check_theorem2(spec()).ok);
}

namespace {
std::string field_of(const std::string& text) {
  try {
    parse_spec_toml(text, "inline");
  } catch (const SpecError& e) {
    return e.field();
  }
  return "(accepted)";
}
const char* kGood = R"(
[plant]
states = ["x"]
A = [[-1]]
b = [1]
c = [1]
d = [0]
[[uncertain]]
name = "k"
min = 1
max = 2
[reference]
d = [0.0]
)";
std::string replaced(std::string s, const std::string& from, const std::string& to) {
  s.replace(s.find(from), from.size(), to);
  return s;
}
}  // namespace

TEST(SpecErrors, NamedFields) {
  EXPECT_EQ(field_of(kGood), "(accepted)");
  EXPECT_EQ(field_of(replaced(kGood, "max = 2", "max = 0.5")), "uncertain[0].min");  // inverted box
  EXPECT_EQ(field_of(replaced(kGood, "min = 1", "min = nan")), "uncertain[0].min");
  EXPECT_EQ(field_of(replaced(kGood, "d = [0.0]", "d = []")), "reference.d");  // r = 0
  EXPECT_EQ(field_of(replaced(kGood, "A = [[-1]]", "A = [[\"-1 +\"]]")), "plant.A[0][0]");
  EXPECT_EQ(field_of(replaced(kGood, "A = [[-1]]", "A = [[\"1/k\"]]")), "plant.A[0][0]");
  EXPECT_EQ(field_of(replaced(kGood, "b = [1]", "b = [1, 2]")), "plant.b");
  EXPECT_EQ(field_of(replaced(kGood, "A = [[-1]]", "A = [[-1")), "(file)");  // malformed TOML
  EXPECT_EQ(field_of(replaced(kGood, "[[uncertain]]\nname = \"k\"\nmin = 1\nmax = 2\n", "uncertain = []\n")), "uncertain");
}

TEST(Generality, CharpolyMatchesEigenForRandomMatrix) {
  std::mt19937 rng(7);
  std::normal_distribution<double> nd;
  Eigen::MatrixXd m(6, 6);
  std::vector<std::vector<double>> v(6, std::vector<double>(6));
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) v[i][j] = m(i, j) = nd(rng);
  }
  const auto p = charpoly(v, 0.0, 1.0);
  const Eigen::VectorXcd ev = Eigen::EigenSolver<Eigen::MatrixXd>(m, false).eigenvalues();
  for (int k = 0; k < 6; ++k) {
    std::complex<double> val = 0;
    for (double c : p) val = val * ev(k) + c;
    EXPECT_LT(std::abs(val), 1e-8);
  }
}
