#include "imptrack/timing/log_mode.hpp"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "imptrack/timing/analyzer.hpp"

namespace imptrack::timing {
namespace {

const nlohmann::json* find_id(const nlohmann::json& report, std::uint32_t key) {
  if (!report.contains("ids")) return nullptr;
  const auto& ids = report["ids"];
  auto it = ids.find(id_string(key));
  return it == ids.end() ? nullptr : &*it;
}

std::uint64_t count_of(const nlohmann::json* j) {
  return j ? j->value("count", std::uint64_t{0}) : 0;
}

std::uint64_t lost_of(const nlohmann::json* j) {
  if (!j || !j->contains("counter") || (*j)["counter"].is_null()) return 0;
  return (*j)["counter"].value("lost", std::uint64_t{0});
}

}  // namespace

std::string_view mode_name(LogMode m) {
  switch (m) {
    case LogMode::realtime: return "realtime";
    case LogMode::lockstep: return "lockstep";
    case LogMode::bus_paced: return "bus-paced";
    case LogMode::unknown: break;
  }
  return "unknown";
}

std::optional<LogMode> parse_log_mode(std::string_view s) {
  if (s == "auto") return std::nullopt;
  if (s == "realtime") return LogMode::realtime;
  if (s == "lockstep") return LogMode::lockstep;
  if (s == "bus-paced") return LogMode::bus_paced;
  throw std::invalid_argument("--mode: '" + std::string(s) +
                              "' is not one of auto, lockstep, realtime, bus-paced");
}

nlohmann::json log_mode(const nlohmann::json& report, const ModeHints& h) {
  using nlohmann::json;
  const json* sensor = find_id(report, h.sensor_key);
  const json* sync = h.sync_key ? find_id(report, *h.sync_key) : nullptr;
  const std::uint64_t n_sensor = count_of(sensor), n_sync = count_of(sync);
  LogMode mode = LogMode::unknown;
  std::string source = "detected", reason;
  if (h.given) {
    mode = *h.given;
    source = "given";
    reason = "given with --mode";
  } else if (n_sync >= 10 && 2 * n_sync >= n_sensor) {
    mode = LogMode::bus_paced;
    reason = fmt::format("{} SYNC frames ({}) for {} SENSOR frames: one SYNC per plant step",
                         n_sync, id_string(*h.sync_key), n_sensor);
  } else if (n_sensor >= 3 && h.control_period_us && *h.control_period_us > 0) {
    const double p50 = (*sensor)["period_us"].value("p50", 0.0);
    const double T = *h.control_period_us;
    const double rel = std::abs(p50 - T) / T;
    if (rel <= 0.10) {
      mode = LogMode::realtime;
      reason = fmt::format(
          "median SENSOR period {:.1f} us within 10 % of the control period {:.1f} us ({})", p50, T,
          h.control_period_source);
    } else {
      // Off the period: lockstep if every SENSOR was answered in turn (the plant waits for each
      // COMMAND), otherwise a real-time run whose senders did not hold their deadlines.
      const json& l = report.contains("latency_us") ? report["latency_us"] : json::object();
      const double answered = static_cast<double>(l.value("count", std::uint64_t{0}));
      const double unpaired = static_cast<double>(l.value("unpaired_commands", std::uint64_t{0}));
      const double n = static_cast<double>(n_sensor);
      if (answered >= 0.99 * n && unpaired <= 0.01 * n) {
        mode = LogMode::lockstep;
        reason = fmt::format(
            "median SENSOR period {:.1f} us is {:.0f} % off the control period {:.1f} us ({}), no "
            "SYNC, and every SENSOR "
            "answered in turn: the loop is not paced by a clock (a lockstep simulation); give "
            "--mode to override",
            p50, 100.0 * rel, T, h.control_period_source);
      } else {
        mode = LogMode::realtime;
        reason = fmt::format(
            "median SENSOR period {:.1f} us is {:.0f} % off the control period {:.1f} us ({}) and "
            "only {:.0f} of {:.0f} "
            "SENSOR frames were answered in turn: a real-time run whose senders did not hold the "
            "period; give --mode "
            "to override",
            p50, 100.0 * rel, T, h.control_period_source, answered, n);
      }
    }
  } else {
    reason =
        n_sensor < 3
            ? "fewer than 3 SENSOR frames"
            : "no control period known (GenMsgCycleTime of the sensor frame or --control-rate)";
    reason += ": wall-clock figures are shown as they are; give --mode";
  }
  json out;
  out["mode"] = std::string(mode_name(mode));
  out["source"] = source;
  out["reason"] = reason;
  const bool wall = mode == LogMode::realtime || mode == LogMode::unknown;
  out["wall_clock"] = wall ? "the loop's timing" : "the simulation's speed, not the loop's timing";
  out["plant_time"] = nullptr;
  if (wall) return out;

  // Plant time: one step per SENSOR (lockstep) or SYNC (bus-paced) frame; counter jumps are
  // steps whose frame was lost.
  const bool by_sync = mode == LogMode::bus_paced && sync && n_sync > 0;
  const json* step = by_sync ? sync : sensor;
  const std::uint32_t step_key = by_sync ? *h.sync_key : h.sensor_key;
  json pt;
  pt["step_frame"] = id_string(step_key);
  const std::uint64_t frames = count_of(step), lost = lost_of(step);
  const std::uint64_t steps = frames + lost;
  pt["steps"] = steps;
  pt["step_frames"] = frames;
  pt["lost_steps"] = lost;
  pt["counter_checked"] = step && step->contains("counter") && !(*step)["counter"].is_null();
  const double wall_s = report.value("duration_s", 0.0);
  pt["wall_duration_s"] = wall_s;
  std::optional<double> plant_s;
  if (h.control_period_us && *h.control_period_us > 0) {
    pt["control_period_us"] = *h.control_period_us;
    pt["control_period_source"] = h.control_period_source;
    pt["control_rate_hz"] = 1e6 / *h.control_period_us;
    plant_s = static_cast<double>(steps) * *h.control_period_us * 1e-6;
    pt["plant_duration_s"] = *plant_s;
    pt["speed_vs_real_time"] = wall_s > 0 ? *plant_s / wall_s : 0.0;
  } else {
    pt["control_period_us"] = nullptr;
  }
  json per_id = json::object();
  double load = 0.0, load_worst = 0.0;
  const json* bl = report.contains("bus_load") ? &report["bus_load"] : nullptr;
  for (const auto& [key, j] : report["ids"].items()) {
    json e;
    const std::uint64_t n = j.value("count", std::uint64_t{0});
    e["frames"] = n;
    e["frames_per_step"] = steps ? static_cast<double>(n) / static_cast<double>(steps) : 0.0;
    if (j.contains("name")) e["name"] = j["name"];
    e["lost"] = j["counter"].is_null() ? json(nullptr) : j["counter"]["lost"];
    if (plant_s && *plant_s > 0) {
      const double rate = static_cast<double>(n) / *plant_s;
      e["rate_hz_plant_time"] = rate;
      const double wall_rate = j.value("rate_hz", 0.0);
      if (bl && wall_rate > 0) {
        const double scale = rate / wall_rate;
        load += bl->at("per_id_percent").value(key, 0.0) * scale;
        load_worst += bl->at("per_id_percent_worst_case").value(key, 0.0) * scale;
      }
    }
    e["rate_hz_wall_clock"] = j.value("rate_hz", 0.0);
    per_id[key] = e;
  }
  pt["per_id"] = per_id;
  if (plant_s && bl) {
    pt["bus_load_percent_at_plant_rates"] = load;
    pt["bus_load_percent_worst_case_at_plant_rates"] = load_worst;
    pt["bitrate"] = bl->value("bitrate", 0.0);
  }
  if (report.contains("latency_us")) {
    const auto& l = report["latency_us"];
    pt["answered"] = l.value("count", std::uint64_t{0});
    pt["unanswered_sensors"] = l.value("unanswered_sensors", std::uint64_t{0});
    pt["unpaired_commands"] = l.value("unpaired_commands", std::uint64_t{0});
    pt["wall_clock_turnaround_us"] = {
        {"p50", l.value("p50", 0.0)}, {"p99", l.value("p99", 0.0)}, {"max", l.value("max", 0.0)}};
  }
  pt["note"] =
      "in plant time every step has its period by construction; what the log shows is whether each "
      "step had its frames "
      "(frames per step, counter losses) and whether every SENSOR was answered by its COMMAND "
      "(echoed counter). The "
      "wall-clock periods, gaps, jitter and rates are the simulation's speed; the wall-clock "
      "turnaround is the firmware "
      "process's, not a real-time latency.";
  out["plant_time"] = pt;
  return out;
}

bool wall_clock_is_loop_time(const nlohmann::json& mode) {
  if (!mode.is_object()) return true;
  const std::string m = mode.value("mode", std::string("unknown"));
  return m == "realtime" || m == "unknown";
}

std::string format_log_mode(const nlohmann::json& mode) {
  std::string o;
  if (!mode.is_object()) return o;
  o += fmt::format("Mode: {} ({}: {})\n  wall-clock timestamps are {}\n",
                   mode.value("mode", std::string("unknown")), mode.value("source", std::string()),
                   mode.value("reason", std::string()), mode.value("wall_clock", std::string()));
  const auto& pt = mode["plant_time"];
  if (pt.is_null()) return o;
  o += fmt::format(
      "  plant time: {} steps by {} frames ({} lost steps{})", pt["steps"].get<std::uint64_t>(),
      pt["step_frame"].get<std::string>(), pt["lost_steps"].get<std::uint64_t>(),
      pt["counter_checked"].get<bool>() ? ", from its alive counter" : ", counter not checked");
  if (!pt["control_period_us"].is_null())
    o += fmt::format(
        " of {:.1f} us = {:.3f} s of plant time in {:.3f} s of wall clock ({:.2f}x real time)",
        pt["control_period_us"].get<double>(), pt["plant_duration_s"].get<double>(),
        pt["wall_duration_s"].get<double>(), pt["speed_vs_real_time"].get<double>());
  o += "\n  frames per plant step:";
  for (const auto& [key, e] : pt["per_id"].items()) {
    o += fmt::format(" {} {} {:.4f}", key, e.value("name", std::string()),
                     e["frames_per_step"].get<double>());
    if (e.contains("rate_hz_plant_time"))
      o += fmt::format(" ({:.2f} Hz)", e["rate_hz_plant_time"].get<double>());
    o += ";";
  }
  o += "\n";
  if (pt.contains("answered"))
    o += fmt::format(
        "  answers: {} SENSOR frames answered by their COMMAND, {} unanswered, {} unpaired "
        "commands\n",
        pt["answered"].get<std::uint64_t>(), pt["unanswered_sensors"].get<std::uint64_t>(),
        pt["unpaired_commands"].get<std::uint64_t>());
  if (pt.contains("bus_load_percent_at_plant_rates"))
    o += fmt::format(
        "  bus load at the plant-time rates: {:.2f} % (worst-case stuffing {:.2f} %) at {:.0f} "
        "bit/s\n",
        pt["bus_load_percent_at_plant_rates"].get<double>(),
        pt["bus_load_percent_worst_case_at_plant_rates"].get<double>(),
        pt["bitrate"].get<double>());
  o += "  the wall-clock periods, gaps, jitter, rates and latencies below are the simulation's "
       "speed, not the loop's timing\n";
  return o;
}

}  // namespace imptrack::timing
