// imptrack-bench-loop: in-process closed-loop throughput.
//
// Times model::run_closed_loop (the exact discrete hydraulic plant + the firmware controller in
// double with the generated 1 kHz parameters, one sample of delay, nominal q, y_r = 0.02 sin 0.2t,
// F_L = 1000 sin 0.2t) and exports the same loop as one discrete linear system for
// scipy.signal.dlsim (tools/bench/scipy_loop.py):
//
//   X = [x_p v_p P_L | z1 z2 z3 | x_c1 x_c2 | u_prev],  input r[k] = y_r(kT),  output y = x_p
//   [x; z]+ = Phi_p [x; z] + Gamma_p u_prev        (the plant's exact ZOH matrices, with the
//                                                  disturbance exosystem, from DiscretePlant)
//   x_c+    = Phi x_c + Gamma (C x - r)            (the generated compensator)
//   u_prev+ = c_c x_c + f_2 x                      (delay 1: the command acts one period later)
//
// For the comparison to be apples-to-apples the controller runs with limits of +-1e30 V (no
// saturation; the shipped +-10 V are never reached in this run, peak_abs_u says by how much) and
// without bus quantisation, so both sides compute the same linear recursion from the same initial
// state (the bumpless enable from rest gives x_c = 0) and the same input sequence (exported).
//
//   imptrack-bench-loop [--duration 60] [--repeat 5] [--export FILE] [--out FILE]
//                       [--scaling 6,60,600]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "imptrack/controller.hpp"
#include "imptrack/model/closed_loop.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/plant.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"

namespace {

namespace hp = imptrack::params::hydraulic_1khz;
namespace model = imptrack::model;
using Json = nlohmann::json;
using CtrlD = imptrack::Controller<double, double, 3, 2>;

constexpr double kNoLimit = 1e30;

CtrlD linear_controller() {
  auto p = hp::kDouble;
  p.u_min = -kNoLimit;
  p.u_max = kNoLimit;
  CtrlD c;
  if (CtrlD::create(p, c) != imptrack::ParamCheck::kOk)
    throw std::runtime_error("parameters rejected");
  return c;
}

model::LoopSpec loop_spec(double duration_s, bool record) {
  model::LoopSpec s;
  s.q = model::kQNominal;
  s.rate_hz = hp::kRateHz;
  s.delay_samples = 1;
  s.duration_s = duration_s;
  s.record = record;
  s.bus_quantisation = false;
  return s;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct Timing {
  long steps = 0;
  std::vector<double> runs_s;
  model::LoopResult last;
};

Timing time_loop(double duration_s, int repeat) {
  Timing t;
  for (int i = 0; i < repeat; ++i) {
    CtrlD c = linear_controller();
    const auto t0 = std::chrono::steady_clock::now();
    t.last = model::run_closed_loop(c, loop_spec(duration_s, false));
    const auto t1 = std::chrono::steady_clock::now();
    t.runs_s.push_back(std::chrono::duration<double>(t1 - t0).count());
  }
  t.steps = t.last.steps;
  return t;
}

Json matrix_json(const Eigen::MatrixXd& m) {
  Json a = Json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    Json row = Json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(m(i, j));
    a.push_back(row);
  }
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  double duration_s = 60.0;
  int repeat = 5;
  std::string export_path, out_path, scaling_text;
  CLI::App app{"imptrack in-process closed-loop throughput and the dlsim export"};
  app.add_option("--duration", duration_s, "simulated time, s")->capture_default_str();
  app.add_option("--repeat", repeat, "timed runs (the median counts)")->capture_default_str();
  app.add_option("--export", export_path,
                 "write the closed-loop matrices, input and C++ trajectory (JSON)");
  app.add_option("--out", out_path, "write the timing results (JSON)");
  app.add_option("--scaling", scaling_text,
                 "comma-separated simulated durations for the scaling figures");
  CLI11_PARSE(app, argc, argv);
  if (!(duration_s > 0) || repeat < 1) {
    std::fprintf(stderr, "imptrack-bench-loop: --duration must be > 0 and --repeat >= 1\n");
    return 2;
  }

  // Warm-up (page faults, caches), then the timed runs.
  (void)time_loop(std::min(duration_s, 1.0), 1);
  const Timing t = time_loop(duration_s, repeat);
  const double med = median(t.runs_s);
  Json res = {{"what",
               "model::run_closed_loop, double, generated 1 kHz parameters, delay 1, nominal q, "
               "linear (limits +-1e30, no bus quantisation)"},
              {"rate_hz", hp::kRateHz},
              {"duration_s", duration_s},
              {"steps", t.steps},
              {"runs_s", t.runs_s},
              {"median_s", med},
              {"steps_per_s", static_cast<double>(t.steps) / med},
              {"best_steps_per_s",
               static_cast<double>(t.steps) / *std::min_element(t.runs_s.begin(), t.runs_s.end())},
              {"max_abs_error_m_last_10s", t.last.max_abs_error_window},
              {"peak_abs_u_v", t.last.peak_abs_u}};

  if (!scaling_text.empty()) {
    Json sc = Json::array();
    std::stringstream ss(scaling_text);
    std::string item;
    while (std::getline(ss, item, ',')) {
      const double d = std::stod(item);
      const Timing ts = time_loop(d, std::max(1, std::min(repeat, 9)));
      const double m = median(ts.runs_s);
      sc.push_back({{"duration_s", d},
                    {"steps", ts.steps},
                    {"median_s", m},
                    {"steps_per_s", static_cast<double>(ts.steps) / m}});
    }
    res["scaling"] = sc;
  }

  if (!export_path.empty()) {
    // The same loop as one linear system (see the header comment).
    const auto s = model::hydraulic_model(model::kQNominal);
    const model::DiscretePlant plant(s.a, s.b, s.d, s.c, 1.0 / hp::kRateHz,
                                     model::SineDisturbance{});
    const Eigen::MatrixXd& pp = plant.phi();    // 6 x 6
    const Eigen::VectorXd& gp = plant.gamma();  // 6
    const auto& k = hp::kDouble;
    constexpr int n = 9;
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
    Eigen::MatrixXd b = Eigen::MatrixXd::Zero(n, 1);
    Eigen::MatrixXd c = Eigen::MatrixXd::Zero(1, n);
    a.topLeftCorner(6, 6) = pp;
    a.block(0, 8, 6, 1) = gp;
    for (int i = 0; i < 2; ++i) {
      for (int j = 0; j < 3; ++j) a(6 + i, j) = k.gamma[i] * s.c(j);
      for (int j = 0; j < 2; ++j) a(6 + i, 6 + j) = k.phi[i][j];
      b(6 + i, 0) = -k.gamma[i];
    }
    for (int j = 0; j < 3; ++j) a(8, j) = k.f2[j];
    for (int j = 0; j < 2; ++j) a(8, 6 + j) = k.c_c[j];
    for (int j = 0; j < 3; ++j) c(0, j) = s.c(j);
    Eigen::VectorXd x0 = Eigen::VectorXd::Zero(n);
    x0(4) = 1.0;  // z = [sin 0, cos 0, 1]
    x0(5) = 1.0;

    CtrlD ctrl = linear_controller();
    const model::LoopResult rec = model::run_closed_loop(ctrl, loop_spec(duration_s, true));
    // Self-check in C++: the matrices reproduce run_closed_loop's trajectory.
    Eigen::VectorXd x = x0;
    double self_diff = 0.0;
    for (std::size_t i = 0; i < rec.y.size(); ++i) {
      self_diff = std::max(self_diff, std::abs((c * x)(0) - rec.y[i]));
      x = a * x + b * rec.y_r[i];
    }
    res["matrix_self_check_max_abs_diff_m"] = self_diff;
    Json ex = {{"dt", 1.0 / hp::kRateHz},
               {"A", matrix_json(a)},
               {"B", matrix_json(b)},
               {"C", matrix_json(c)},
               {"D", Json::array({Json::array({0.0})})},
               {"x0", std::vector<double>(x0.data(), x0.data() + n)},
               {"state_names", {"x_p", "v_p", "P_L", "z1", "z2", "z3", "x_c1", "x_c2", "u_prev"}},
               {"r", rec.y_r},
               {"y_cpp", rec.y},
               {"ref_amplitude", 0.02},
               {"ref_omega", 0.2}};
    std::ofstream o(export_path);
    if (!o) {
      std::fprintf(stderr, "imptrack-bench-loop: cannot write %s\n", export_path.c_str());
      return 1;
    }
    o << ex.dump() << "\n";
  }

  const std::string text = res.dump(2);
  if (!out_path.empty()) std::ofstream(out_path) << text << "\n";
  std::printf("%s\n", text.c_str());
  return 0;
}
