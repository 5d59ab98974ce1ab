// imptrack-sil-inprocess: SIL scenarios in lockstep with plant and firmware in one process,
// frames over the in-process bus (imptrack/sil/inprocess.hpp), no kernel and no VM.
//
// Writes OUT the way `sil-launch scenarios` does on a vcan, so tools/sil/sil-report.py and
// imptrack-timing read it unchanged: candump.log (every frame of every scenario, one after
// another, candump -L format on simulated time; --no-log: none), backend ("inprocess"),
// <name>.csv, <name>.plant.json (plus "bus": "inprocess"), <name>.fw.json, <name>.log (the
// plant's closing line). Scenarios: NAME (min, nominal, max, v0..v7) or NAME=beta,ktp,kf (what
// imptrack-plant --list prints). --params selects the firmware's parameter set; with --spec FILE
// the plant is the spec's (sil/plant/spec_plant.hpp) and the scenarios are NAME (nominal,
// v0..v<2^l-1> of the spec's box) or NAME=name=value,... (the parameters not named nominal).
// Exit status: 0 every scenario ran, 1 one failed, 2 bad usage.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "imptrack/model/hydraulic.hpp"
#include "imptrack/sil/cli.hpp"
#include "imptrack/sil/firmware_setup.hpp"
#include "imptrack/sil/inprocess.hpp"
#include "imptrack/sil/param_spec.hpp"
#include "nonlinear_options.hpp"  // sil/plant: the nonlinear plant's options
#include "options.hpp"            // sil/plant: the option ranges and parse_list
#include "spec_plant.hpp"         // sil/plant: a design spec's points

namespace {

namespace ip = imptrack::sil::inprocess;
namespace plant = imptrack::plant;
using imptrack::sil::with_range;

constexpr const char* kProg = "imptrack-sil-inprocess";
// Simulated gap between two scenarios in the session's log (a new firmware boots each time).
constexpr std::int64_t kScenarioGapNs = 1'000'000'000;

struct Options {
  std::string out;
  ip::Settings s;
  std::string disturbance_text = "1000,0.2,0";
  std::string plant = "linear";
  plant::NonlinearOptions nonlinear;
  bool no_log = false;
  bool no_csv = false;
  bool list_params = false;
  std::string spec_path;
  std::vector<std::string> scenarios;
};

// With --spec: NAME (nominal, v0..) or NAME=name=value,...
ip::Scenario parse_spec_scenario(const std::string& arg, const imptrack::design::Spec& spec,
                                 const imptrack::sil::Checker& ck) {
  ip::Scenario sc;
  const auto eq = arg.find('=');
  sc.name = arg.substr(0, eq);
  if (sc.name.empty() || sc.name.find('/') != std::string::npos || sc.name[0] == '.') {
    ck.usage("scenario '" + arg + "': the name must be non-empty, without '/' or a leading '.'");
  }
  if (eq == std::string::npos) {
    plant::SpecPoint p;
    if (!plant::spec_named_point(spec, sc.name, p)) {
      ck.usage("scenario '" + arg + "': with --spec, nominal, v0..v" +
               std::to_string((std::size_t{1} << spec.l()) - 1) + " or NAME=name=value,...");
    }
    sc.spec_q = p.q;
    return sc;
  }
  if (const std::string why = plant::parse_spec_q(spec, arg.substr(eq + 1), sc.spec_q);
      !why.empty()) {
    ck.usage("scenario " + sc.name + ": " + why);
  }
  return sc;
}

ip::Scenario parse_scenario(const std::string& arg, const imptrack::model::SineDisturbance& d,
                            const imptrack::sil::Checker& ck) {
  ip::Scenario sc;
  sc.disturbance = d;
  const auto eq = arg.find('=');
  sc.name = arg.substr(0, eq);
  if (sc.name.empty() || sc.name.find('/') != std::string::npos || sc.name[0] == '.') {
    ck.usage("scenario '" + arg + "': the name must be non-empty, without '/' or a leading '.'");
  }
  if (eq == std::string::npos) {
    const auto named = imptrack::model::named_scenarios(sc.name);
    if (named.size() != 1) {
      ck.usage("scenario '" + arg + "': allowed min, nominal, max, v0..v7 or NAME=beta,ktp,kf");
    }
    sc.q = named[0].q;
    return sc;
  }
  const std::string what = "scenario " + sc.name;
  const auto v = plant::parse_list(arg.substr(eq + 1), 3, what.c_str(), ck);
  const imptrack::model::QBox box;
  const double f = plant::lim::kQFactor;
  ck.real((what + " beta").c_str(), v[0], {box.lo.beta / f, box.hi.beta * f, "Pa"});
  ck.real((what + " ktp").c_str(), v[1], {0.0, box.hi.ktp * f, "m^3/(Pa s)"});
  ck.real((what + " kf").c_str(), v[2], {box.lo.kf / f, box.hi.kf * f, "m^2/s"});
  sc.q = {v[0], v[1], v[2]};
  return sc;
}

bool write_json(const std::string& path, const nlohmann::json& j) {
  imptrack::sil::OutputFile f;
  std::string err;
  if (!f.open(path, err) || !imptrack::sil::write_and_commit(f, j.dump(2) + "\n", err)) {
    std::fprintf(stderr, "%s: %s\n", kProg, err.c_str());
    return false;
  }
  return true;
}

int run(int argc, char** argv) {
  const imptrack::sil::Checker ck(kProg);
  Options o;
  CLI::App app{"imptrack SIL in one process: lockstep scenarios over the in-process bus"};
  app.add_option("--out", o.out, "output directory (created; required but with --list-params)");
  app.add_option("--rate", o.s.rate_hz, "control rate (the generated parameters': 1000 Hz)")
      ->capture_default_str();
  app.add_option("--duration", o.s.duration_s,
                 with_range("simulated seconds per scenario", plant::lim::kDuration))
      ->capture_default_str();
  app.add_option("--window", o.s.window_s,
                 with_range("error statistics over the last seconds", plant::lim::kWindow))
      ->capture_default_str();
  app.add_option("--delay", o.s.delay, "command delay in samples (0 | 1)")->capture_default_str();
  app.add_option("--arith", o.s.arith, "the firmware's scalar type")
      ->check(CLI::IsMember({"double", "float", "fixed"}))
      ->capture_default_str();
  app.add_option("--plant", o.plant,
                 "plant model: linear (the paper's) | nonlinear (docs/nonlinear-plant.md)")
      ->capture_default_str();
  plant::add_nonlinear_options(app, o.nonlinear);
  app.add_option("--disturbance", o.disturbance_text,
                 "load force amplitude,omega,offset (N, rad/s, N)")
      ->capture_default_str();
  app.add_option("--sensor-set", o.s.sensor_set,
                 "the SENSOR layout on the bus, plant and firmware alike (default: the parameter "
                 "set's); hydraulic_position_pressure leaves the velocity off the bus");
  app.add_option("--noise-seed", o.s.noise_seed, "sensor noise seed")->capture_default_str();
  app.add_option("--noise-position", o.s.noise_position, "sensor noise std (m)");
  app.add_option("--noise-velocity", o.s.noise_velocity, "sensor noise std (m/s)");
  app.add_option("--noise-pressure", o.s.noise_pressure, "sensor noise std (Pa)");
  app.add_option("--pressure-offset", o.s.pressure_offset,
                 "sensor model: the load pressure's zero error (Pa)");
  app.add_option("--position-resolution", o.s.position_resolution,
                 "sensor model: the position sensor's resolution (m; 0: the SENSOR LSB only)");
  app.add_flag("--no-log", o.no_log, "no candump.log (the log costs more than the simulation)");
  app.add_flag("--no-csv", o.no_csv, "no signals CSV");
  app.add_option("--params", o.s.params,
                 "the firmware's compiled-in parameter set (--list-params lists them)")
      ->capture_default_str();
  app.add_flag("--list-params", o.list_params,
               "print the parameter sets (name, n, r, rate, delay, spec) and exit");
  app.add_option("--spec", o.spec_path,
                 "a design spec: its linear plant, disturbance and reference classes; the "
                 "parameter set must have been synthesised for it, else exit 2");
  app.add_option("scenarios", o.scenarios,
                 "NAME (min, nominal, max, v0..v7) or NAME=beta,ktp,kf; with --spec NAME "
                 "(nominal, v0..) or NAME=name=value,...");
  ck.parse(app, argc, argv);
  if (o.list_params) {
    std::fputs(imptrack::sil::firmware::param_set_table().c_str(), stdout);
    return std::fflush(stdout) == 0 && !std::ferror(stdout) ? 0 : 1;
  }
  if (o.out.empty()) ck.usage("--out is required");
  if (o.scenarios.empty()) ck.usage("scenarios: at least one is required");
  imptrack::design::Spec spec;
  if (!o.spec_path.empty()) {
    std::string why;
    if (!imptrack::sil::firmware::load_spec(o.spec_path, spec, why)) ck.usage(why);
    o.s.spec = &spec;
    if (app.count("--disturbance") > 0) ck.usage("--disturbance does not apply with --spec");
  }
  if (!plant::parse_plant_model(o.plant, o.s.plant_model)) {
    ck.usage("--plant '" + o.plant + "': must be linear or nonlinear");
  }
  if (const std::string why = ip::check(o.s); !why.empty()) ck.usage(why);
  if (const std::string why = ip::sensor_set_refusal(o.s); !why.empty()) {
    std::fprintf(stderr, "%s: %s\n", kProg, why.c_str());
  }
  const auto dv = plant::parse_list(o.disturbance_text, 3, "--disturbance", ck);
  ck.real("--disturbance amplitude", dv[0], plant::lim::kForce);
  ck.real("--disturbance omega", dv[1], plant::lim::kOmega);
  ck.real("--disturbance offset", dv[2], plant::lim::kForceOffset);
  std::vector<ip::Scenario> scenarios;
  for (const auto& a : o.scenarios) {
    scenarios.push_back(o.s.spec != nullptr ? parse_spec_scenario(a, spec, ck)
                                            : parse_scenario(a, {dv[0], dv[1], dv[2]}, ck));
  }
  for (std::size_t i = 0; i < scenarios.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if (scenarios[i].name == scenarios[j].name) {
        ck.usage("scenario '" + scenarios[i].name + "' given twice (its outputs would collide)");
      }
    }
  }

  if (o.s.plant_model == plant::PlantModel::kNonlinear) {
    for (const ip::Scenario& sc : scenarios) {  // each scenario's q, at the plant step
      o.s.nonlinear = plant::nonlinear_params(o.nonlinear, sc.q, 1.0 / o.s.rate_hz, ck);
    }
  } else {
    for (const char* opt : plant::kNonlinearOptionNames) {
      if (app.count(opt) > 0) ck.usage(std::string(opt) + " applies to --plant nonlinear only");
    }
  }

  std::error_code ec;
  std::filesystem::create_directories(o.out, ec);
  if (ec) ck.usage("--out '" + o.out + "': " + ec.message());
  const auto path = [&](const std::string& leaf) { return o.out + "/" + leaf; };
  imptrack::sil::OutputFile log;
  std::string err;
  if (!o.no_log && !log.open(path("candump.log"), err)) ck.usage("--out: " + err);
  {
    std::FILE* b = std::fopen(path("backend").c_str(), "w");
    if (b == nullptr || std::fputs("inprocess\n", b) < 0 || std::fclose(b) != 0) {
      ck.usage("--out: cannot write " + path("backend"));
    }
  }

  // The unit of the position (and the error) in the closing line, as imptrack-plant's.
  const imptrack::protocol::SensorLayout* layout =
      o.s.spec != nullptr ? plant::spec_sensor_layout(spec) : nullptr;
  const char* position_unit = layout != nullptr ? layout->x[0].unit : "m";
  int status = imptrack::sil::kExitOk;
  std::int64_t t0 = 0;
  for (std::size_t i = 0; i < scenarios.size(); ++i) {
    const ip::Scenario& sc = scenarios[i];
    imptrack::sil::OutputFile csv;
    if (!o.no_csv && !csv.open(path(sc.name + ".csv"), err)) ck.usage("--out: " + err);
    ip::Outputs out;
    out.csv = csv.is_open() ? csv.get() : nullptr;
    out.candump_log = log.is_open() ? log.get() : nullptr;
    out.log_t0_ns = t0;
    const auto start = std::chrono::steady_clock::now();
    const ip::Result r = ip::run(sc, o.s, out);
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    t0 = r.end_time_ns + kScenarioGapNs;
    bool ok = r.ok();
    if (csv.is_open()) {
      if (!ok) {
        csv.discard();  // all or nothing, as imptrack-plant
      } else if (!csv.commit(err)) {
        std::fprintf(stderr, "%s: %s\n", kProg, err.c_str());
        ok = false;
      }
    }
    ok = write_json(path(sc.name + ".plant.json"), ip::plant_summary_json(sc, o.s, r)) && ok;
    ok = write_json(path(sc.name + ".fw.json"), ip::firmware_stats_json(o.s, r)) && ok;
    const auto& st = r.plant.stats;
    char line[256];
    if (r.ok()) {
      std::snprintf(
          line, sizeof line,
          "imptrack-plant: %s: %ld steps, max|e| last %.0f s = %.3e %s, peak |u| = %.3f V",
          sc.name.c_str(), st.steps, o.s.window_s, st.max_abs_error_window, position_unit,
          st.peak_abs_u);
    } else {
      std::snprintf(line, sizeof line, "imptrack-plant: run failed: %s", r.failure.c_str());
    }
    if (std::FILE* f = std::fopen(path(sc.name + ".log").c_str(), "w")) {
      std::fprintf(f, "%s\n", line);
      ok = std::fclose(f) == 0 && ok;
    } else {
      ok = false;
    }
    if (!ok) status = imptrack::sil::kExitRunFailed;
    std::fprintf(stderr, "[%zu/%zu] %-10s %-6s %6.3f s  %s\n", i + 1, scenarios.size(),
                 sc.name.c_str(), ok ? "ok" : "FAILED", wall, line);
  }
  if (log.is_open() && !log.commit(err)) {
    std::fprintf(stderr, "%s: candump.log: %s\n", kProg, err.c_str());
    status = imptrack::sil::kExitRunFailed;
  }
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {  // a bug, not bad input: every input is checked first
    std::fprintf(stderr, "%s: internal error: %s\n", kProg, e.what());
    return imptrack::sil::kExitRunFailed;
  }
}
