// imptrack-plant's outputs (outputs.hpp).
#include "outputs.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <numbers>
#include <string>

namespace imptrack::plant {

namespace {

// "rad/s" -> "rad_per_s", "A" -> "a": a column-name suffix.
std::string unit_suffix(const char* unit) {
  std::string out;
  for (const char* c = unit; *c != '\0'; ++c) {
    if (*c == '/') {
      out += "_per_";
    } else if (*c == ' ' || *c == '^') {
      out += '_';
    } else {
      out += static_cast<char>(std::tolower(static_cast<unsigned char>(*c)));
    }
  }
  return out;
}

}  // namespace

std::string csv_header(const protocol::SensorLayout& layout) {
  if (protocol::same_states(layout, protocol::kHydraulicSensor)) {
    return "k,t_s,y_r_m,x_p_m,v_p_mps,p_l_pa,f_l_n,u_cmd_v,u_applied_v,e_m\n";
  }
  // Another plant: the states by the layout's names and units; the disturbance's unit is the
  // spec's, not known here: "w".
  const std::string pos = unit_suffix(layout.x[0].unit);
  std::string h = "k,t_s,y_r_" + pos;
  for (const protocol::SensorSignal& s : layout.x) {
    h += std::string(",") + s.state + "_" + unit_suffix(s.unit);
  }
  return h + ",w,u_cmd_v,u_applied_v,e_" + pos + "\n";
}

void write_csv_header(std::FILE* f, const protocol::SensorLayout& layout) {
  std::fputs(csv_header(layout).c_str(), f);
}

// One row per control step, so its cost is in every step: std::to_chars instead of fprintf
// (about 4 x faster here, and 6 x under the VM's emulation, where fprintf's conversion of a
// double is a large part of the plant's own time per step). to_chars with a precision is
// specified as printf's %.Ne / %.Nf in the C locale, so the bytes are the same as before.
namespace {
char* put_fixed6(char* p, char* end, double v) {
  return std::to_chars(p, end, v, std::chars_format::fixed, 6).ptr;
}
char* put_sci9(char* p, char* end, double v) {
  return std::to_chars(p, end, v, std::chars_format::scientific, 9).ptr;
}
}  // namespace

void write_csv_row(std::FILE* f, const CsvRow& r, bool with_u_cmd) {
  // Widest row: k (20) + 3 x %.6f of a value near DBL_MAX (sign, 309 digits, point, 6
  // decimals: 317 each) + 6 x %.9e (sign, 11 digits and point, e, exponent sign, 3 digits: 17
  // each) + 9 commas and the newline = 1083 bytes, so no conversion can run out of room.
  char buf[1536];
  char* const end = buf + sizeof buf;
  char* p = std::to_chars(buf, end, r.k).ptr;
  *p++ = ',';
  p = put_fixed6(p, end, r.t_s);
  for (const double v : {r.y_r, r.x_p, r.v_p, r.p_l, r.f_l}) {
    *p++ = ',';
    p = put_sci9(p, end, v);
  }
  *p++ = ',';
  if (with_u_cmd) {
    p = put_fixed6(p, end, r.u_cmd);
  } else {
    p = std::copy_n("nan", 3, p);
  }
  *p++ = ',';
  p = put_fixed6(p, end, r.u_applied);
  *p++ = ',';
  p = put_sci9(p, end, r.e);
  *p++ = '\n';
  std::fwrite(buf, 1, static_cast<std::size_t>(p - buf), f);
}

nlohmann::json summary_json(const RunInfo& run, const Stats& st, std::uint32_t kernel_drops,
                            std::int64_t grid_overruns,
                            const imptrack::sil::RealtimeReport& realtime,
                            const std::string& failure) {
  const double rms =
      st.n_window > 0 ? std::sqrt(st.sum_sq_window / static_cast<double>(st.n_window)) : 0.0;
  // The hydraulic axis's error in m (the keys every report reads); another plant's in the unit
  // of its position signal, named in "units".
  const protocol::SensorLayout& layout =
      run.layout != nullptr ? *run.layout : protocol::kHydraulicSensor;
  const bool hydraulic = protocol::same_states(layout, protocol::kHydraulicSensor);
  nlohmann::json j = {
      {"name", run.name},
      {"q", {{"beta", run.q.beta}, {"ktp", run.q.ktp}, {"kf", run.q.kf}}},
      {"mode", run.mode},
      {"rate_hz", run.rate_hz},
      {"time_scale", run.time_scale},
      {"delay_samples", run.delay_samples},
      {"steps", st.steps},
      {"steps_requested", run.steps_requested},
      {hydraulic ? "max_abs_error_m_last_10s" : "max_abs_error_last_10s", st.max_abs_error_window},
      {hydraulic ? "rms_error_m_last_10s" : "rms_error_last_10s", rms},
      {"peak_abs_voltage_v", st.peak_abs_u},
      {"sensor_frames", st.sensor_frames},
      {"command_frames", st.command_frames},
      {"commands_matched", st.commands_matched},
      {"commands_unmatched", st.commands_unmatched},
      {"command_bad_frames", st.command_bad},
      {"foreign_frames", st.foreign_frames},
      {"command_timeouts", st.timeouts},
      {"cycle_timeouts", st.cycle_timeouts},
      {"status_bad_frames", st.status_bad},
      {"send_failures", st.send_failures},
      {"fault_resets", st.fault_resets},
      {"command_loss_events", st.command_loss_events},
      {"fw_fault_commands", st.fw_fault_commands},
      {"kernel_drops", kernel_drops},
      {"grid_overruns", grid_overruns},
      {"realtime", imptrack::sil::to_json(realtime)}};
  if (!hydraulic) {
    nlohmann::json units = nlohmann::json::object();
    units["sensor_layout"] = layout.name;
    units["error"] = layout.x[0].unit;
    for (const protocol::SensorSignal& s : layout.x) units[s.state] = s.unit;
    j["units"] = units;
  }
  {
    const SensorModel& m = run.sensors;
    const double noise[3] = {m.noise_position, m.noise_velocity, m.noise_pressure};
    nlohmann::json sig = nlohmann::json::object();
    for (std::size_t i = 0; i < protocol::kSensorStates; ++i) {
      const protocol::SensorSignal& s = layout.x[i];
      nlohmann::json e = {{"signal", s.name},
                          {"present", s.present},
                          {"unit", s.unit},
                          {"lsb", s.signal.factor},
                          {"noise_std", noise[i]}};
      if (i == 0) e["resolution"] = m.position_resolution;
      if (i == 2) e["offset"] = m.pressure_offset;
      sig[s.state] = e;
    }
    j["sensors"] = {{"set", layout.name}, {"signals", sig}};
  }
  j["plant_model"] = run.plant_model;
  if (run.extremes != nullptr) {
    const model::ActuatorExtremes& e = *run.extremes;
    j["nonlinear"] = {{"p1_min_pa", e.p1_min},
                      {"p1_max_pa", e.p1_max},
                      {"p2_min_pa", e.p2_min},
                      {"p2_max_pa", e.p2_max},
                      {"spool_limit_time_s", e.spool_limit_s},
                      {"cavitation_time_s", e.cavitation_s},
                      {"end_stop_contacts", e.end_stop_contacts}};
    if (run.nonlinear != nullptr)
      j["nonlinear"]["parameters"] = nonlinear_params_json(*run.nonlinear);
  }
  j["status"] = failure.empty() ? "ok" : "failed";
  if (!failure.empty()) j["reason"] = failure;
  return j;
}

nlohmann::json nonlinear_params_json(const model::ElectroHydraulicParams& p) {
  return {{"effects",
           {{"spool_dynamics", p.spool_dynamics},
            {"spool_stroke_limit", p.spool_stroke_limit},
            {"turbulent_orifice", p.turbulent_orifice},
            {"variable_volumes", p.variable_volumes},
            {"cavitation", p.cavitation},
            {"coulomb_friction", p.coulomb_friction},
            {"end_stops", p.end_stops}}},
          {"spool_natural_freq_hz", p.spool_omega / (2.0 * std::numbers::pi)},
          {"spool_damping", p.spool_zeta},
          {"spool_limit_voltage_v", p.spool_limit_voltage},
          {"supply_pressure_pa", p.supply_pressure},
          {"tank_pressure_pa", p.tank_pressure},
          {"transition_pressure_pa", p.transition_pressure},
          {"cavitation_pressure_pa", p.cavitation_pressure},
          {"viscous_damping_n_s_per_m", p.k.damping},
          {"coulomb_force_n", p.coulomb_force},
          {"breakaway_force_n", p.stribeck_force},
          {"stribeck_velocity_m_per_s", p.stribeck_velocity},
          {"tanh_velocity_m_per_s", p.tanh_velocity},
          {"half_stroke_m", p.half_stroke},
          {"stop_stiffness_n_per_m", p.stop_stiffness},
          {"stop_damping_n_s_per_m", p.stop_damping},
          {"rk4_substeps", p.substeps}};
}

int commit_outputs(imptrack::sil::OutputFile& csv, imptrack::sil::OutputFile& summary,
                   const nlohmann::json& j, bool failed) {
  int rc = failed ? imptrack::sil::kExitRunFailed : imptrack::sil::kExitOk;
  std::string err;
  if (csv.is_open()) {
    if (failed) {
      csv.discard();
    } else if (!csv.commit(err)) {
      std::fprintf(stderr, "imptrack-plant: --csv: %s\n", err.c_str());
      rc = imptrack::sil::kExitRunFailed;
    }
  }
  if (summary.is_open() && !imptrack::sil::write_and_commit(summary, j.dump(2) + "\n", err)) {
    std::fprintf(stderr, "imptrack-plant: --summary: %s\n", err.c_str());
    rc = imptrack::sil::kExitRunFailed;
  }
  return rc;
}

}  // namespace imptrack::plant
