// imptrack-design: the paper's finite-step design, robust-stability certificates, sampled-data
// verification and the firmware parameter header. See tools/design/README.md.
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "design.hpp"
#include "estimator.hpp"
#include "imptrack/tools/data_file.hpp"
#include "output_feedback.hpp"
#include "spec.hpp"

using namespace imptrack::design;
using Json = nlohmann::json;

namespace {

constexpr int kBadInput = 2;

struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Stopwatch {
  using Clock = std::chrono::steady_clock;
  Clock::time_point start = Clock::now(), last = start;
  double lap() {  // s since the previous lap (or the start)
    const auto now = Clock::now();
    const double d = std::chrono::duration<double>(now - last).count();
    last = now;
    return d;
  }
  [[nodiscard]] double total() const {
    return std::chrono::duration<double>(Clock::now() - start).count();
  }
};

std::vector<std::string> gain_names(const Spec& s) {
  std::vector<std::string> v;
  for (std::size_t i = 0; i < s.r(); ++i) v.push_back("f1" + std::to_string(i + 1));
  for (std::size_t j = 0; j < s.n(); ++j) v.push_back("f2" + std::to_string(j + 1));
  return v;
}

std::vector<double> parse_gains(const std::string& text, std::size_t want) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || end == item.c_str() || *end != '\0' || !std::isfinite(x)) {
      throw BadInput("--gains: '" + item + "' is not a finite number");
    }
    v.push_back(x);
  }
  if (v.size() != want) {
    throw BadInput("--gains: expected " + std::to_string(want) +
                   " comma-separated values (n + r), got " + std::to_string(v.size()));
  }
  return v;
}

// An output option must name a file that can be created: checked before any computation (bad
// input, exit 2) by creating and removing its temporary, so a directory that does not exist, a
// path that is a directory and a file system that refuses the file (/proc, read-only) are all
// found before minutes of synthesis are spent.
void check_output_path(const std::string& option, const std::string& path) {
  if (path.empty()) return;
  const std::filesystem::path p(path);
  const std::filesystem::path dir =
      p.has_parent_path() ? p.parent_path() : std::filesystem::path(".");
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    throw BadInput(option + ": directory '" + dir.string() + "' does not exist");
  }
  if (std::filesystem::is_directory(p, ec))
    throw BadInput(option + ": '" + path + "' is a directory");
  const std::string tmp = path + ".tmp";
  const bool existed = std::filesystem::exists(tmp, ec);
  {
    std::ofstream probe(tmp, std::ios::binary | std::ios::app);
    if (!probe)
      throw BadInput(option + ": cannot create '" + tmp +
                     "' (the file is written there, then renamed)");
  }
  if (!existed) std::filesystem::remove(tmp, ec);
}

// All outputs are written only after every computation succeeded: each goes to a temporary
// next to it, and only when all temporaries are complete are they renamed into place (a failed
// write removes the temporaries and leaves no output; the caller exits 1).
void write_outputs(const std::vector<std::pair<std::string, std::string>>& files) {
  std::vector<std::pair<std::string, std::string>> staged;  // temporary, final
  auto discard = [&] {
    std::error_code ec;
    for (const auto& t : staged) std::filesystem::remove(t.first, ec);
  };
  for (const auto& [path, text] : files) {
    if (path.empty()) continue;
    const std::string tmp = path + ".tmp";
    std::ofstream o(tmp, std::ios::binary | std::ios::trunc);
    if (o) staged.emplace_back(tmp, path);
    if (o) o << text;
    if (o) o.flush();
    if (o) o.close();
    if (!o) {
      discard();
      throw std::runtime_error("cannot write '" + path + "'");
    }
  }
  for (const auto& [tmp, path] : staged) {
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) {
      discard();
      throw std::runtime_error("cannot rename '" + tmp + "' to '" + path + "': " + ec.message());
    }
  }
}

Json q_json(const Spec& s, const std::vector<double>& q) {
  Json j = Json::object();
  for (std::size_t i = 0; i < s.l(); ++i) j[s.params[i].name] = q[i];
  return j;
}

std::string q_str(const Spec& s, const std::vector<double>& q) {
  std::string o = "(";
  for (std::size_t i = 0; i < s.l(); ++i) o += (i ? ", " : "") + s.params[i].name + "=" + g6(q[i]);
  return o + ")";
}

struct Options {
  std::string spec = imptrack::tools::data_file("specs/hydraulic.toml");
  std::string json, header, gains, estimator_header, difference_header;
  double rate = 0;
  int delay = -1;
  bool no_min_rate = false;
  bool no_min_spool = false;
};

Json box_json(const Spec& s, const ParamBox& b) {
  Json j = Json::object();
  for (std::size_t i = 0; i < s.l(); ++i) j[s.params[i].name] = {b[i].first, b[i].second};
  return j;
}

std::string box_str(const Spec& s, const ParamBox& b) {
  std::string o;
  for (std::size_t i = 0; i < s.l(); ++i)
    o += (i ? ", " : "") + s.params[i].name + " [" + g6(b[i].first) + ", " + g6(b[i].second) + "]";
  return o;
}

// Beyond the box: the robustness margin of the loop as built (with the spool if the spec has
// it) and, for a spec with [robustness], the check over the design box.
Json robustness_report(const Spec& s, const std::vector<double>& f, double rate, int delay) {
  const auto t0 = std::chrono::steady_clock::now();
  const Spec ls = loop_spec(s);
  const std::vector<double> g = loop_gains(s, f);
  const char* loop = s.actuator.present ? "with the spool" : "pure-gain valve";
  const RobustMargin rm = robustness_margin(ls, g, 1.0 / rate, delay);
  Json j = {{"loop", loop},
            {"margin", rm.margin},
            {"capped", rm.capped},
            {"max_spectral_radius", rm.rho_at},
            {"box", box_json(s, scaled_box(s, rm.margin))},
            {"unstable_at", rm.above > 0 ? Json(rm.above) : Json(nullptr)},
            {"max_spectral_radius_above", rm.above > 0 ? Json(rm.rho_above) : Json(nullptr)},
            {"worst_q_above", rm.above > 0 ? q_json(s, rm.worst_q_above) : Json(nullptr)},
            {"box_checks", rm.checks}};
  std::cout << "robustness margin (" << loop << ", sampled data at " << g6(rate) << " Hz, delay "
            << delay << "): " << g6(rm.margin);
  if (rm.capped) std::cout << " or more (stable as far as the scan and the physical limits go)";
  std::cout << " = Q scaled by " << g6(rm.margin)
            << " about its centre, clipped to the physical limits: "
            << box_str(s, scaled_box(s, rm.margin)) << " (rho " << g6(rm.rho_at) << ")";
  if (rm.above > 0)
    std::cout << "; unstable at " << g6(rm.above) << " (rho " << g6(rm.rho_above) << " at "
              << q_str(s, rm.worst_q_above) << ")";
  std::cout << " [" << rm.checks << " box checks]\n";
  if (s.robust.present) {
    const ParamBox db = design_box(s);
    const Spec ds = with_box(s, db), dls = loop_spec(ds);
    const SdResult sd = analyze_sampled(dls, g, 1.0 / rate, delay, 9, true);
    const CtResult ct = analyze_continuous(dls, g);
    const bool ok = std::isfinite(sd.rho) && sd.rho < 1.0;
    Json d = {{"margin_required", s.robust.margin},
              {"box", box_json(s, db)},
              {"sampled",
               {{"max_spectral_radius", std::isfinite(sd.rho) ? Json(sd.rho) : Json(nullptr)},
                {"stable", ok},
                {"worst_q", q_json(s, ds.to_q(sd.worst_t))}}},
              {"continuous",
               {{"certified", ct.cert.certified},
                {"boxes", ct.cert.boxes},
                {"stop", stop_text(ct.cert.stop)},
                {"proven_fraction", ct.cert.proven_fraction},
                {"max_real_part_grid", ct.max_real_part_grid},
                {"worst_grid_q", q_json(s, ct.worst_grid_q)}}}};
    std::cout << "design box (robustness.margin " << g6(s.robust.margin) << " and the spec's "
              << "extensions): " << box_str(s, db) << "\n  " << loop << ": sampled data max "
              << "spectral radius " << (std::isfinite(sd.rho) ? g6(sd.rho) : "not computable")
              << " (vertices + 9^l grid + local refinement) at " << q_str(s, ds.to_q(sd.worst_t))
              << " -> " << (ok ? "stable" : "UNSTABLE") << "; continuous time: certified "
              << (ct.cert.certified ? "YES" : "NO") << " (" << ct.cert.boxes << " boxes, "
              << stop_text(ct.cert.stop) << "), max real part over vertices + 9^l grid "
              << g6(ct.max_real_part_grid) << "\n";
    if (s.actuator.present) {  // and the paper's pure-gain valve (the fast-spool limit)
      const SdResult sp = analyze_sampled(ds, f, 1.0 / rate, delay, 9, true);
      d["sampled_pure_gain"] = {
          {"max_spectral_radius", std::isfinite(sp.rho) ? Json(sp.rho) : Json(nullptr)},
          {"stable", std::isfinite(sp.rho) && sp.rho < 1.0},
          {"worst_q", q_json(s, ds.to_q(sp.worst_t))}};
      std::cout << "  pure-gain valve: sampled data max spectral radius "
                << (std::isfinite(sp.rho) ? g6(sp.rho) : "not computable") << " at "
                << q_str(s, ds.to_q(sp.worst_t)) << "\n";
    }
    j["design_box"] = d;
  } else {
    j["design_box"] = nullptr;
  }
  std::cout << "  ["
            << g6(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count())
            << " s]\n";
  return j;
}

// [sensors]: the loop with each estimator beside full-state feedback (output_feedback.hpp).
Json output_feedback_report(const Spec& s, const std::vector<double>& f, double rate, int delay,
                            bool with_min_rate, OutputFeedbackReport* keep) {
  const auto t0 = std::chrono::steady_clock::now();
  const OutputFeedbackReport r = output_feedback_analysis(s, f, rate, delay, with_min_rate);
  if (keep) *keep = r;
  print_output_feedback(std::cout, s, r);
  Json j;
  for (std::size_t i : r.measured) j["measured"].push_back(s.states[i]);
  j["rho_required"] = r.rho_required;
  j["observer_certified"] = r.observer_certified;
  j["difference_certified"] = r.difference_certified;
  auto num = [](double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); };
  for (const LoopCertificate& c : r.loops) {
    Json l = {{"estimator", c.name}, {"applicable", c.applicable}};
    if (!c.applicable) {
      l["why_not"] = c.why_not;
      j["loops"].push_back(l);
      continue;
    }
    l["rule"] = c.rule;
    l["bandwidth_hz"] = c.est.bandwidth_hz;
    if (c.est.kind == Estimator::Kind::kObserver) l["channel"] = s.states[c.est.channel];
    l["max_spectral_radius"] = num(c.sd.rho);
    l["worst_q"] = q_json(s, c.worst_q);
    l["stable"] = c.stable;
    l["decay_margin_met"] = c.decay_ok;
    l["robustness_margin"] = {
        {"margin", c.margin.margin},
        {"capped", c.margin.capped},
        {"unstable_at", c.margin.above > 0 ? Json(c.margin.above) : Json(nullptr)},
        {"max_spectral_radius_above", c.margin.above > 0 ? num(c.margin.rho_above) : Json(nullptr)},
        {"worst_q_above", c.margin.above > 0 ? q_json(s, c.margin.worst_q_above) : Json(nullptr)}};
    l["min_stable_rate_hz"] = c.rates_done
                                  ? Json{{"delay0", c.rate0.rate_hz}, {"delay1", c.rate1.rate_hz}}
                                  : Json{{"skipped", true}};
    j["loops"].push_back(l);
  }
  std::cout << "  ["
            << g6(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count())
            << " s]\n";
  return j;
}

// Full analysis of gains f; fills the report and prints it.
Json analyze(const Spec& s, const std::vector<double>& f, double rate, int delay,
             bool with_min_rate, bool with_min_spool, OutputFeedbackReport* of = nullptr) {
  Json rep;
  const auto names = gain_names(s);
  rep["spec"] = s.name;
  for (std::size_t i = 0; i < f.size(); ++i) rep["gains"][names[i]] = f[i];
  std::cout << "gains:";
  for (std::size_t i = 0; i < f.size(); ++i) std::cout << " " << names[i] << "=" << g6(f[i]);
  std::cout << "\n";
  try {
    const Chain ch = find_chain(s);
    const auto e = eps_from_gains(ch, f);
    rep["eps"] = e;
    std::cout << "eps (finite-step parameterisation):";
    for (double x : e) std::cout << " " << g6(x);
    std::cout << "\n";
  } catch (const SpecError&) {
    rep["eps"] = Json::array();
  }
  auto t0 = std::chrono::steady_clock::now();
  const CtResult ct = analyze_continuous(s, f);
  const double t_ct = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  rep["continuous"] = {{"certified", ct.cert.certified},
                       {"boxes", ct.cert.boxes},
                       {"budget_exhausted", ct.cert.budget_exhausted},
                       {"stop", stop_text(ct.cert.stop)},
                       {"proven_fraction", ct.cert.proven_fraction},
                       {"max_pending_boxes", ct.cert.max_pending},
                       {"max_real_part_grid", ct.max_real_part_grid},
                       {"worst_grid_q", q_json(s, ct.worst_grid_q)}};
  std::cout << "continuous time: certified " << (ct.cert.certified ? "YES" : "NO")
            << " (Lienard-Chipart, interval "
            << "arithmetic, " << ct.cert.boxes << " boxes)";
  if (ct.cert.certified) {
    rep["continuous"]["min_relative_lower_bound"] = ct.cert.min_rel_lower;
    rep["continuous"]["weakest_condition"] = ct.cert.weakest;
    std::cout << "; smallest proven lower bound " << g6(ct.cert.min_rel_lower)
              << " x its centre value (" << ct.cert.weakest << ")";
  }
  std::cout << "\n";
  if (!ct.cert.certified && ct.counter_source != "prover") {
    std::cout << "  undecided: " << stop_text(ct.cert.stop) << "; proven on "
              << g6(100.0 * ct.cert.proven_fraction) << " % of the box\n";
  }
  if (!ct.counter_q.empty()) {
    const std::string cond =
        ct.counter_source == "prover" ? ct.cert.failed_condition : "max real part on the grid";
    rep["continuous"]["counterexample"] = {{"q", q_json(s, ct.counter_q)},
                                           {"source", ct.counter_source},
                                           {"condition", cond},
                                           {"root_re", ct.counter_root.real()},
                                           {"root_im", ct.counter_root.imag()}};
    std::cout << "  counterexample q = " << q_str(s, ct.counter_q) << ": "
              << (ct.counter_source == "prover" ? ct.cert.failed_condition + " <= 0"
                                                : "unstable grid point")
              << ", closed-loop root " << g6(ct.counter_root.real())
              << (ct.counter_root.imag() >= 0 ? "+" : "") << g6(ct.counter_root.imag()) << "j\n";
  }
  std::cout << "  max real part over vertices + 9^l grid: " << g6(ct.max_real_part_grid) << " at "
            << q_str(s, ct.worst_grid_q) << "  [" << g6(t_ct) << " s]\n";

  t0 = std::chrono::steady_clock::now();
  const SdResult sd = analyze_sampled(s, f, 1.0 / rate, delay, 9, true);
  const double t_sd = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // A closed-loop matrix that is not finite (a discretisation that overflowed) gives rho = inf:
  // reported as not computable and never as stable.
  const bool rho_ok = std::isfinite(sd.rho);
  rep["sampled"] = {{"rate_hz", rate},
                    {"delay_samples", delay},
                    {"max_spectral_radius", rho_ok ? Json(sd.rho) : Json(nullptr)},
                    {"stable", rho_ok && sd.rho < 1.0},
                    {"worst_q", q_json(s, s.to_q(sd.worst_t))}};
  std::cout
      << "sampled data at " << g6(rate) << " Hz, delay " << delay << ": max spectral radius "
      << (rho_ok ? g6(sd.rho)
                 : std::string(
                       "not computable (the discretisation at this rate would lose more than 1e-10 "
                       "relative accuracy, or the loop overflowed)"))
      << " (vertices + 9^l grid + local refinement) at " << q_str(s, s.to_q(sd.worst_t)) << " -> "
      << (rho_ok && sd.rho < 1.0 ? "stable" : "UNSTABLE") << "  [" << g6(t_sd) << " s]\n";
  if (s.actuator.present) {
    // The loop as built: the spool between the command and the valve, the same gains (the spool
    // states are not measured), the same ZOH, delay and box check as above.
    const Spec ls = loop_spec(s);
    const std::vector<double> g = loop_gains(s, f);
    const double hz = s.actuator.natural_freq_hz, zeta = s.actuator.damping;
    t0 = std::chrono::steady_clock::now();
    const CtResult ct5 = analyze_continuous(ls, g);
    const SdResult sd5 = analyze_sampled(ls, g, 1.0 / rate, delay, 9, true);
    const bool ok5 = std::isfinite(sd5.rho);
    Json act = {{"spool_natural_freq_hz", hz},
                {"spool_damping", zeta},
                {"continuous",
                 {{"certified", ct5.cert.certified},
                  {"boxes", ct5.cert.boxes},
                  {"stop", stop_text(ct5.cert.stop)},
                  {"proven_fraction", ct5.cert.proven_fraction},
                  {"max_real_part_grid", ct5.max_real_part_grid},
                  {"worst_grid_q", q_json(s, ct5.worst_grid_q)}}},
                {"sampled",
                 {{"rate_hz", rate},
                  {"delay_samples", delay},
                  {"max_spectral_radius", ok5 ? Json(sd5.rho) : Json(nullptr)},
                  {"stable", ok5 && sd5.rho < 1.0},
                  {"worst_q", q_json(s, s.to_q(sd5.worst_t))}}}};
    std::cout << "with the spool (natural frequency " << g6(hz) << " Hz, damping " << g6(zeta)
              << "; plant n + 2 = " << ls.n() << " states):\n  continuous time: certified "
              << (ct5.cert.certified ? "YES" : "NO") << " (" << ct5.cert.boxes << " boxes, "
              << stop_text(ct5.cert.stop) << "); max real part over vertices + 9^l grid "
              << g6(ct5.max_real_part_grid) << "\n  sampled data at " << g6(rate) << " Hz, delay "
              << delay << ": max spectral radius " << (ok5 ? g6(sd5.rho) : "not computable")
              << " (vertices + 9^l grid + local refinement) at " << q_str(s, s.to_q(sd5.worst_t))
              << " -> " << (ok5 && sd5.rho < 1.0 ? "stable" : "UNSTABLE") << "\n";
    // better damped valves, up to spool_damping_max (the loop is not monotone in the damping)
    Json zj = Json::array();
    const std::vector<double> zs = spool_dampings(s);
    for (std::size_t i = 1; i < zs.size(); ++i) {
      const SdResult sz = analyze_sampled(with_spool(s, hz, zs[i]), g, 1.0 / rate, delay, 9, true);
      const bool okz = std::isfinite(sz.rho) && sz.rho < 1.0;
      zj.push_back({{"damping", zs[i]},
                    {"max_spectral_radius", std::isfinite(sz.rho) ? Json(sz.rho) : Json(nullptr)},
                    {"stable", okz},
                    {"worst_q", q_json(s, s.to_q(sz.worst_t))}});
      std::cout << "  damping " << g6(zs[i]) << ": sampled data max spectral radius "
                << (std::isfinite(sz.rho) ? g6(sz.rho) : "not computable") << " at "
                << q_str(s, s.to_q(sz.worst_t)) << " -> " << (okz ? "stable" : "UNSTABLE") << "\n";
    }
    act["spool_damping_max"] = s.actuator.damping_max;
    act["sampled_dampings"] = zj;
    if (with_min_spool && zs.size() > 1) {
      const MinSpool mz = min_spool_bandwidth(s, f, 1.0 / rate, delay, zs.back());
      const bool found = mz.natural_freq_hz > 0;
      act["min_spool_bandwidth_damping_max"] = {
          {"damping", zs.back()},
          {"natural_freq_hz", found ? Json(mz.natural_freq_hz) : Json(nullptr)},
          {"margin", found ? Json(hz / mz.natural_freq_hz) : Json(nullptr)},
          {"monotone", mz.monotone}};
      std::cout << "  min spool bandwidth at damping " << g6(zs.back()) << ": "
                << (found ? g6(mz.natural_freq_hz) + " Hz; the spec's spool is " +
                                g6(hz / mz.natural_freq_hz) + " x that"
                          : std::string("none up to ") + g6(mz.hi_hz) + " Hz")
                << (mz.monotone ? "" : " (NOT monotone)") << "\n";
    }
    if (with_min_spool) {
      const MinSpool ms = min_spool_bandwidth(s, f, 1.0 / rate, delay, zeta);
      const bool found = ms.natural_freq_hz > 0;
      act["min_spool_bandwidth"] = {
          {"natural_freq_hz", found ? Json(ms.natural_freq_hz) : Json(nullptr)},
          {"max_spectral_radius", found ? Json(ms.rho_at) : Json(nullptr)},
          {"unstable_below_hz", ms.below_hz > 0 ? Json(ms.below_hz) : Json(nullptr)},
          {"max_spectral_radius_below", ms.below_hz > 0 ? Json(ms.rho_below) : Json(nullptr)},
          {"margin", found ? Json(hz / ms.natural_freq_hz) : Json(nullptr)},
          {"monotone", ms.monotone},
          {"scan_hz", {ms.lo_hz, ms.hi_hz}},
          {"box_checks", ms.checks}};
      std::cout << "  min spool bandwidth (natural frequency at damping " << g6(zeta) << "): ";
      if (!found) {
        std::cout << "none: unstable up to " << g6(ms.hi_hz) << " Hz";
      } else {
        std::cout << g6(ms.natural_freq_hz) << " Hz (rho " << g6(ms.rho_at) << ")";
        if (ms.below_hz > 0)
          std::cout << ", unstable at " << g6(ms.below_hz) << " Hz (rho " << g6(ms.rho_below)
                    << ")";
        else std::cout << " = the slowest scanned";
        std::cout << "; the spec's spool is " << g6(hz / ms.natural_freq_hz) << " x that";
      }
      std::cout << " (scan " << g6(ms.lo_hz) << "-" << g6(ms.hi_hz)
                << " Hz, 10/decade + bisection, " << ms.checks << " box checks; "
                << (ms.monotone ? "stability monotone in the frequency on the scan"
                                : "NOT monotone: stable islands below")
                << ")\n";
    } else {
      act["min_spool_bandwidth"] = {{"natural_freq_hz", nullptr}, {"skipped", true}};
    }
    const double t5 = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::cout << "  [" << g6(t5) << " s]\n";
    rep["actuator"] = act;
  } else {
    rep["actuator"] = nullptr;
  }
  rep["robustness"] = robustness_report(s, f, rate, delay);
  if (with_min_rate) {
    t0 = std::chrono::steady_clock::now();
    Json mr;
    for (int dl : {0, 1}) {
      const MinRate m = min_stable_rate(s, f, dl);
      mr["delay" + std::to_string(dl)] = m.rate_hz;
      mr["monotone_delay" + std::to_string(dl)] = m.monotone;
      std::cout << "min stable rate, delay " << dl << ": ";
      if (m.rate_hz == 0) std::cout << "none up to " << g6(m.hi_hz) << " Hz";
      else std::cout << g6(m.rate_hz) << " Hz";
      std::cout << " (searched " << g6(m.lo_hz) << "-" << g6(m.hi_hz)
                << " Hz, 10 rates/decade + bisection; "
                << (m.monotone ? "stability monotone in the rate on the scan"
                               : "NOT monotone: stable islands below")
                << ")\n";
    }
    const double t_mr =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::cout << "  [" << g6(t_mr) << " s]\n";
    rep["min_stable_rate_hz"] = mr;
  } else {
    rep["min_stable_rate_hz"] = {{"delay0", nullptr}, {"delay1", nullptr}, {"skipped", true}};
  }
  rep["output_feedback"] = s.sensors.present
                               ? output_feedback_report(s, f, rate, delay, with_min_rate, of)
                               : Json(nullptr);
  return rep;
}

std::string range_str(double lo, double hi) {
  return "(" + (lo == 0 ? std::string("0") : g6(lo)) + ", " +
         (std::isinf(hi) ? std::string("inf") : g6(hi)) + ")";
}

void print_intervals(const std::vector<StepInterval>& iv) {
  for (const auto& si : iv) {
    std::cout << "  step " << si.step + 1 << " (eps" << si.step << "): ";
    if (si.components.empty()) {
      std::cout << "no robust eps found";
    } else if (si.inf_grid == 0 && std::isinf(si.sup_grid)) {
      std::cout << "robust for all eps > 0 scanned (no upper bound found)";
    } else {
      std::cout << "robust on " << range_str(si.inf_grid, si.sup_grid) << " [grid]";
    }
    if (si.components.size() > 1) {
      std::cout << "; robust set on the scan not an interval:";
      for (std::size_t i = 0; i < si.components.size(); ++i) {
        std::cout << (i ? " u " : " ")
                  << range_str(si.components[i].first, si.components[i].second);
      }
    }
    if (si.certified)
      std::cout << "; certified [" << g6(si.cert_lo) << ", " << g6(si.cert_hi) << "] (" << si.boxes
                << " boxes)";
    else std::cout << "; " << si.status;
    std::cout << "\n";
  }
}

Json intervals_json(const std::vector<StepInterval>& iv) {
  auto num = [](double v) { return std::isinf(v) ? Json("inf") : Json(v); };
  Json a = Json::array();
  for (const auto& si : iv) {
    Json comps = Json::array();
    for (const auto& [lo, hi] : si.components) comps.push_back({num(lo), num(hi)});
    a.push_back({{"eps", si.step},
                 {"inf_grid", num(si.inf_grid)},
                 {"sup_grid", num(si.sup_grid)},
                 {"components", comps},
                 {"given_inside", si.given_inside},
                 {"certified", si.certified},
                 {"certified_lo", si.cert_lo},
                 {"certified_hi", si.cert_hi},
                 {"status", si.status},
                 {"boxes", si.boxes},
                 {"max_pending_boxes", si.max_pending}});
  }
  return a;
}

// The observer's header text if it is asked for and its loop is certified; `ok` false (and
// nothing to write) if it is asked for and not certified.
std::string estimator_header(const Options& o, const Spec& s, const OutputFeedbackReport& r,
                             const std::vector<double>& f, const std::string& provenance,
                             bool& ok) {
  ok = true;
  if (o.estimator_header.empty()) return "";
  if (!r.observer_certified) {
    ok = false;
    std::cout << "estimator header NOT written (" << o.estimator_header
              << "): the observer loop is not certified (stable with the decay margin over Q)\n";
    return "";
  }
  return make_estimator_header(s, r, f, o.rate, o.delay, provenance);
}

// The namespace of the filtered difference's header: its file name without ".hpp".
std::string difference_namespace(const std::string& path) {
  return std::filesystem::path(path).stem().string();
}

// The filtered difference's header text, the same rule as estimator_header.
std::string difference_header(const Options& o, const Spec& s, const OutputFeedbackReport& r,
                              const std::vector<double>& f, const std::string& provenance,
                              bool& ok) {
  ok = true;
  if (o.difference_header.empty()) return "";
  if (!r.difference_certified) {
    ok = false;
    std::cout << "difference header NOT written (" << o.difference_header
              << "): the filtered difference loop is not certified (stable with the decay margin "
                 "over Q)\n";
    return "";
  }
  return make_estimator_header(s, r, f, o.rate, o.delay, provenance,
                               Estimator::Kind::kFilteredDifference,
                               difference_namespace(o.difference_header));
}

}  // namespace

constexpr const char* kExitCodes =
    "Exit status: 0 ok; 1 run failed (synthesis requirements not met, an output that could not be "
    "written, an internal error); 2 bad usage or bad input (options, spec: the message names the "
    "option or field; nothing is written).";

int main(int argc, char** argv) {
  CLI::App app{
      "imptrack-design: robust internal-model tracking design (finite-step Hurwitz invariance), "
      "certificates, sampled-data verification, firmware header"};
  app.require_subcommand(1);
  app.footer(kExitCodes);
  Options o;
  auto* paper = app.add_subcommand(
      "paper", "Reproduce Section 5: A**, the augmentation chain, eps intervals, gains");
  auto* an = app.add_subcommand(
      "analyze", "Certify gains in continuous time and verify them as a sampled-data loop");
  auto* sy = app.add_subcommand(
      "synthesize", "Finite-step intervals + derivative-free search for sampled-data gains");
  const std::string rate_help = "sample rate in Hz (default: the spec's target.rate_hz); in (lo, " +
                                g6(kMaxRateHz) + "] with lo the larger of " + g6(kMinRateHz) +
                                " Hz and the reference model's Nyquist rate (omega_max / pi)";
  for (auto* sc : {paper, an, sy}) {
    sc->add_option("--spec", o.spec, "plant spec (.toml or .json)")->capture_default_str();
    sc->footer(kExitCodes);
  }
  for (auto* sc : {an, sy}) {
    sc->add_option("--rate", o.rate, rate_help);
    sc->add_option("--delay", o.delay,
                   "command delay in samples, 0 or 1 (default: the spec's target.delay_samples)");
    sc->add_option("--json", o.json, "write a JSON report");
    sc->add_option("--header", o.header, "write the firmware parameter header");
    sc->add_option("--estimator-header", o.estimator_header,
                   "write the observer's firmware header (spec with [sensors]; written only when "
                   "the observer loop is certified, else exit 1)");
    sc->add_option("--difference-header", o.difference_header,
                   "write the filtered difference's firmware header, in the estimator header's "
                   "format, namespace imptrack::params::<file name without .hpp> (spec with "
                   "[sensors]; written only when the difference loop is certified, else exit 1)");
    sc->add_flag("--no-min-rate", o.no_min_rate, "skip the minimum-stable-rate search");
    sc->add_flag("--no-min-spool", o.no_min_spool,
                 "skip the minimum-spool-bandwidth search (spec with [actuator])");
  }
  an->add_option("--gains", o.gains, "F11,F12,...: n + r continuous-time gains, paper order")
      ->required();
  // An unknown first word is named, with the valid subcommands (CLI11 alone would say only "A
  // subcommand is required").
  if (argc >= 2 && argv[1][0] != '-') {
    const std::string cmd = argv[1];
    if (cmd != "paper" && cmd != "analyze" && cmd != "synthesize") {
      std::cerr << "imptrack-design: error: unknown subcommand '" << cmd
                << "' (valid: paper, analyze, synthesize; see imptrack-design --help)\n";
      return kBadInput;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // CLI11's own exit codes (105, 106, ...) are not the project's: every usage error is 2.
    std::string msg = e.what();
    if (msg.find("subcommand is required") != std::string::npos)
      msg = "a subcommand is required (paper, analyze, synthesize)";
    std::cerr << "imptrack-design: error: " << msg << " (see imptrack-design --help)\n";
    return kBadInput;
  }
  Spec s;
  try {
    CLI::App* cmd = an->parsed() ? an : (sy->parsed() ? sy : nullptr);
    if (cmd) {
      check_output_path("--json", o.json);
      check_output_path("--header", o.header);
      if (!o.json.empty() && o.json == o.header)
        throw BadInput("--json and --header name the same file");
      check_output_path("--estimator-header", o.estimator_header);
      if (!o.estimator_header.empty() &&
          (o.estimator_header == o.json || o.estimator_header == o.header))
        throw BadInput("--estimator-header names the same file as --json or --header");
      check_output_path("--difference-header", o.difference_header);
      if (!o.difference_header.empty()) {
        if (o.difference_header == o.json || o.difference_header == o.header ||
            o.difference_header == o.estimator_header)
          throw BadInput(
              "--difference-header names the same file as --json, --header or "
              "--estimator-header");
        const std::string ns = difference_namespace(o.difference_header);
        bool ident = !ns.empty() && !std::isdigit(static_cast<unsigned char>(ns[0])) &&
                     std::filesystem::path(o.difference_header).extension() == ".hpp";
        for (char ch : ns)
          ident = ident && (std::isalnum(static_cast<unsigned char>(ch)) || ch == '_');
        if (!ident)
          throw BadInput("--difference-header: '" + o.difference_header +
                         "': the file name must be <identifier>.hpp (the identifier is the "
                         "header's namespace)");
      }
    }
    s = load_spec(o.spec);
    const bool rate_given = cmd && cmd->count("--rate") > 0,
               delay_given = cmd && cmd->count("--delay") > 0;
    if (!rate_given) o.rate = s.rate_hz;
    if (!delay_given) o.delay = s.delay;
    if (const std::string why = rate_problem(s, o.rate, sy->parsed()); !why.empty()) {
      if (rate_given) throw BadInput("--rate " + g6(o.rate) + ": " + why);
      throw SpecError("target.rate_hz", why);
    }
    if (o.delay != 0 && o.delay != 1) throw BadInput("--delay: must be 0 or 1");
    const Solvability cls = check_solvability(s);
    if (!cls.ok) throw SpecError(cls.field, cls.message);
    std::cout << cls.message << "\n";
    const Solvability sv = check_theorem2(s);
    if (!sv.ok) throw SpecError("reference.d", sv.message);
    std::cout << sv.message << "\n";
    if (!o.estimator_header.empty() && s.measured().size() == s.n())
      throw BadInput(
          "--estimator-header: every state is measured (no [sensors] table leaving a "
          "state unmeasured): there is no estimator");
    if (!o.difference_header.empty() && s.measured().size() == s.n())
      throw BadInput(
          "--difference-header: every state is measured (no [sensors] table leaving a "
          "state unmeasured): there is no estimator");
    if (s.sensors.present) {
      const Solvability ob = check_observability(s);
      if (!ob.ok) throw SpecError(ob.field, ob.message);
      std::cout << ob.message << "\n";
      for (const auto& [key, v] :
           {std::pair<const char*, double>{"sensors.observer_bandwidth_hz",
                                           s.sensors.observer_bandwidth_hz},
            std::pair<const char*, double>{"sensors.difference_cutoff_hz",
                                           s.sensors.difference_cutoff_hz}}) {
        if (v >= 0.5 * o.rate)
          throw SpecError(key, g6(v) + " Hz is not below the Nyquist frequency " +
                                   g6(0.5 * o.rate) + " Hz of the rate " + g6(o.rate) + " Hz");
      }
    }
  } catch (const SpecError& e) {
    std::cerr << "imptrack-design: error: " << e.what() << "\n";
    return kBadInput;
  } catch (const BadInput& e) {
    std::cerr << "imptrack-design: error: " << e.what() << "\n";
    return kBadInput;
  } catch (const std::exception& e) {
    std::cerr << "imptrack-design: internal error while reading the spec: " << e.what() << "\n";
    return 1;
  }
  try {
    const std::string prov_spec = "spec '" + s.name + "'";
    if (paper->parsed()) {
      const Chain ch = find_chain(s);
      const auto names = gain_names(s);
      const std::size_t N = s.n() + s.r();
      std::cout << "augmented system (eq. 9): order n + r = " << N << "; A**(q) is " << N + 1
                << " x " << N + 1 << "\n";
      std::cout << "column transform T (signed permutation) / augmentation chain, core = degree-0 "
                   "column:\n";
      for (std::size_t k = 0; k < N; ++k) {
        std::cout << "  degree " << k << ": " << (ch.sign[k] > 0 ? "+" : "-") << "d p/d "
                  << names[static_cast<std::size_t>(ch.gain[k])]
                  << (k == 0 ? "  (core)" : "  x eps" + std::to_string(k)) << "\n";
      }
      std::cout << "  degree " << N << ": a~(q)  x eps" << N << "\n";
      std::vector<double> eps = s.paper_eps;
      if (eps.empty())
        throw SpecError("paper.eps", "missing: the paper subcommand needs the paper's eps values");
      std::cout
          << "eps intervals over the whole box (eps_1..eps_{k-1} fixed at the paper's values):\n";
      const auto iv = step_intervals(s, ch, eps);
      print_intervals(iv);
      const auto f = gains_from_eps(ch, eps);
      std::cout << "gains from the paper's eps:";
      for (std::size_t i = 0; i < N; ++i) std::cout << " " << names[i] << " " << g6(f[i]);
      std::cout << "\n";
      return 0;
    }
    if (an->parsed()) {
      std::vector<double> f;
      try {
        f = parse_gains(o.gains, s.n() + s.r());
      } catch (const BadInput& e) {
        std::cerr << "imptrack-design: error: " << e.what() << "\n";
        return kBadInput;
      }
      Stopwatch sw;
      OutputFeedbackReport ofr;
      Json rep = analyze(s, f, o.rate, o.delay, !o.no_min_rate, !o.no_min_spool, &ofr);
      std::string hdr;
      if (!o.header.empty())
        hdr = make_header(s, f, o.rate, o.delay,
                          "imptrack-design analyze --gains (" + prov_spec + ")");
      bool est_ok = true;
      const std::string ehdr = estimator_header(
          o, s, ofr, f, "imptrack-design analyze --gains (" + prov_spec + ")", est_ok);
      bool dif_ok = true;
      const std::string dhdr = difference_header(
          o, s, ofr, f, "imptrack-design analyze --gains (" + prov_spec + ")", dif_ok);
      std::cout << "time: total " << g6(sw.total()) << " s\n";
      write_outputs({{o.json, o.json.empty() ? "" : rep.dump(2) + "\n"},
                     {o.header, hdr},
                     {est_ok ? o.estimator_header : "", ehdr},
                     {dif_ok ? o.difference_header : "", dhdr}});
      return est_ok && dif_ok ? 0 : 1;
    }
    if (sy->parsed()) {
      const SynthResult sr = synthesize(s, o.rate, o.delay);
      std::cout << sr.log;
      std::cout << "synthesis: " << g6(sr.seconds) << " s, " << sr.evaluations
                << " objective evaluations (" << sr.start_evaluations
                << " in the pole-placement sweep, " << g6(sr.start_seconds)
                << " s); objective time: stability checks " << g6(sr.t_stability)
                << " s, vertex simulations " << g6(sr.t_simulation) << " s\n";
      Stopwatch sw;
      OutputFeedbackReport ofr;
      Json rep = analyze(s, sr.f, o.rate, o.delay, !o.no_min_rate, !o.no_min_spool, &ofr);
      const double t_analysis = sw.lap();
      const Chain ch = find_chain(s);
      std::cout
          << "eps intervals at the synthesized design (eps_1..eps_{k-1} fixed at its values):\n";
      const auto iv = step_intervals(s, ch, sr.eps);
      print_intervals(iv);
      const double t_steps = sw.lap();
      bool inside = true, inside_cert = true;
      for (const auto& si : iv) {
        const double e = sr.eps[static_cast<std::size_t>(si.step - 1)];
        inside = inside && si.given_inside;
        inside_cert = inside_cert && si.certified && e >= si.cert_lo && e <= si.cert_hi;
      }
      std::cout << "synthesized eps inside the step intervals (grid): " << (inside ? "yes" : "NO")
                << "; inside the certified sub-intervals: " << (inside_cert ? "yes" : "no") << "\n";
      // Performance and the rate margin on the loop as built (with the spool if the spec has it).
      const Spec ls = loop_spec(s);
      const std::vector<double> g = loop_gains(s, sr.f);
      double worst_e = 0, worst_u = 0, worst_ise = 0;
      for (const auto& t : vertices_t(s)) {
        const SimResult r = simulate(ls, g, t, 1.0 / o.rate, o.delay, s.sim_duration);
        worst_e = std::max(worst_e, r.tail_max_e);
        worst_u = std::max(worst_u, r.peak_u);
        worst_ise = std::max(worst_ise, r.ise);
      }
      std::cout << "performance (linear sampled-data simulation"
                << (s.actuator.present ? " with the spool" : "") << ", " << g6(s.sim_duration)
                << " s, all vertices): worst ISE " << g6(worst_ise)
                << (s.output_unit.empty() ? "" : " " + s.output_unit + "^2")
                << " s, worst max|e| over the last " << g6(s.tail_window) << " s " << g6(worst_e)
                << unit_suffix(s.output_unit) << ", peak |u| " << g6(worst_u)
                << unit_suffix(s.input_unit) << "\n";
      const double rho_req = std::exp(-s.min_decay_rate / o.rate);
      const double rate_m = o.rate / s.rate_margin;
      const SdResult sdm = analyze_sampled(ls, g, 1.0 / rate_m, o.delay, 9, true);
      const double rho_m_req = std::exp(-s.min_decay_rate / rate_m);
      std::cout << "rate margin" << (s.actuator.present ? " (with the spool)" : "") << ": at "
                << g6(rate_m) << " Hz, delay " << o.delay << ": max spectral radius " << g6(sdm.rho)
                << " (required <= " << g6(rho_m_req) << ")\n";
      bool ok = rep["continuous"]["certified"].get<bool>() &&
                rep["sampled"]["stable"].get<bool>() &&
                rep["sampled"]["max_spectral_radius"].get<double>() <= rho_req &&
                sdm.rho <= rho_m_req && worst_u <= s.u_limit && worst_e <= s.tail_error_limit;
      if (s.actuator.present) {  // and the decay margin with the spool, at the target rate
        const Json& a = rep["actuator"]["sampled"];
        ok = ok && a["stable"].get<bool>() && a["max_spectral_radius"].get<double>() <= rho_req;
        for (const Json& z : rep["actuator"]["sampled_dampings"])
          ok = ok && z["stable"].get<bool>() && z["max_spectral_radius"].get<double>() <= rho_req;
      }
      bool design_ok = true;  // the design box: stability and the decay margin at the rate
      if (s.robust.present) {
        const Json& d = rep["robustness"]["design_box"];
        design_ok = d["sampled"]["stable"].get<bool>() &&
                    d["sampled"]["max_spectral_radius"].get<double>() <= rho_req;
        if (s.actuator.present) {
          design_ok = design_ok && d["sampled_pure_gain"]["stable"].get<bool>() &&
                      d["sampled_pure_gain"]["max_spectral_radius"].get<double>() <= rho_req;
        }
        std::cout << "design box (robustness.margin " << g6(s.robust.margin)
                  << "): rho <= " << g6(rho_req)
                  << (s.actuator.present ? " with and without the spool" : "") << ": "
                  << (design_ok ? "met" : "NOT MET") << "; robustness margin reached "
                  << g6(rep["robustness"]["margin"].get<double>()) << "\n";
        ok = ok && design_ok;
      }
      // The interval certificate is a requirement for the loop without the spool; with the
      // spool the loop is verified sampled (rho on the grid, above), and its certificate, often
      // undecided at this size, is reported beside the verdict rather than hidden in it.
      const Json spool_cert =
          s.actuator.present ? rep["actuator"]["continuous"]["certified"] : Json(nullptr);
      std::cout << "requirements (certified without the spool, rho"
                << (s.actuator.present ? " without and with the spool" : "") << " <= exp(-"
                << g6(s.min_decay_rate) << " T) = " << g6(rho_req)
                << ", peak |u| <= " << g6(s.u_limit) << unit_suffix(s.input_unit)
                << ", tail |e| <= " << g6(s.tail_error_limit) << unit_suffix(s.output_unit)
                << (s.robust.present ? ", the design box" : "") << "): " << (ok ? "met" : "NOT MET")
                << "\n";
      if (s.actuator.present) {
        std::cout << "continuous-time certificate with the spool (not a requirement): "
                  << (spool_cert.get<bool>() ? "certified" : "NOT certified (undecided)") << "\n";
      }
      const double t_verify = sw.lap();
      rep["synthesis"] = {
          {"optimiser", "NLopt LN_NELDERMEAD on log(eps), start from a pole-placement sweep"},
          {"objective", sr.objective},
          {"evaluations", sr.evaluations},
          {"seconds", sr.seconds},
          {"rho_required", rho_req},
          {"rate_margin",
           {{"rate_hz", rate_m}, {"max_spectral_radius", sdm.rho}, {"required", rho_m_req}}},
          {"worst_ise", worst_ise},
          {"worst_tail_error", worst_e},
          {"peak_u", worst_u},
          {"requirements_met", ok},
          {"certified_with_spool", spool_cert},
          {"design_box_met", s.robust.present ? Json(design_ok) : Json(nullptr)},
          {"step_intervals", intervals_json(iv)}};
      std::string hdr;
      if (!o.header.empty()) {
        char rate[32];
        std::snprintf(rate, sizeof rate, "%g", o.rate);
        hdr = make_header(s, sr.f, o.rate, o.delay,
                          std::string("imptrack-design synthesize --rate ") + rate + " --delay " +
                              std::to_string(o.delay) + " (" + prov_spec + ")");
      }
      bool est_ok = true;
      const std::string ehdr = estimator_header(
          o, s, ofr, sr.f, "imptrack-design synthesize (" + prov_spec + ")", est_ok);
      bool dif_ok = true;
      const std::string dhdr = difference_header(
          o, s, ofr, sr.f, "imptrack-design synthesize (" + prov_spec + ")", dif_ok);
      ok = ok && est_ok && dif_ok;
      const double t_header = sw.lap();
      std::cout << "time: search " << g6(sr.seconds) << " s, analysis " << g6(t_analysis)
                << " s, step intervals " << g6(t_steps) << " s, verification " << g6(t_verify)
                << " s, header " << g6(t_header) << " s, total " << g6(sr.seconds + sw.total())
                << " s\n";
      rep["timing_s"] = {{"search", sr.seconds},
                         {"search_start", sr.start_seconds},
                         {"objective_stability", sr.t_stability},
                         {"objective_simulation", sr.t_simulation},
                         {"analysis", t_analysis},
                         {"step_intervals", t_steps},
                         {"verification", t_verify},
                         {"header", t_header}};
      write_outputs({{o.json, o.json.empty() ? "" : rep.dump(2) + "\n"},
                     {o.header, hdr},
                     {est_ok ? o.estimator_header : "", ehdr},
                     {dif_ok ? o.difference_header : "", dhdr}});
      return ok ? 0 : 1;
    }
  } catch (const SpecError& e) {
    std::cerr << "imptrack-design: error: " << e.what() << "\n";
    return kBadInput;
  } catch (const std::exception& e) {
    std::cerr << "imptrack-design: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
