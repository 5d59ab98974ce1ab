#include "imptrack/timing/schedule_report.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>

#include <fmt/format.h>

#include "imptrack/timing/analyzer.hpp"
#include "imptrack/timing/log_mode.hpp"

namespace imptrack::timing {
namespace {

using nlohmann::json;

// Standard IDs with three hex digits ("0x080"), extended ones with eight.
std::string key_text(std::uint32_t key) {
  if (key & kCanEffFlag) return fmt::format("0x{:08x}", key & kCanEffMask);
  return fmt::format("0x{:03x}", key);
}

bool attr_true(const std::optional<AttrValue>& v) {
  if (!v) return false;
  if (v->is_text)
    return v->text == "1" || v->text == "Yes" || v->text == "yes" || v->text == "true" ||
           v->text == "True";
  return v->number != 0.0;
}

bool is_fd_format(const std::optional<AttrValue>& v) {
  if (!v) return false;
  if (!v->text.empty())
    return v->text.size() >= 3 && v->text.compare(v->text.size() - 3, 3, "_FD") == 0;
  return v->number == 14.0 || v->number == 15.0;  // Vector's VFrameFormat indices without a BA_DEF_
}

const json* log_id(const json* log, std::uint32_t key) {
  if (!log || !log->contains("ids")) return nullptr;
  auto it = (*log)["ids"].find(id_string(key));
  return it == (*log)["ids"].end() ? nullptr : &*it;
}

double us_now() {
  return std::chrono::duration<double, std::micro>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::vector<RtaMessage> rta_set(const std::vector<SetMessage>& v) {
  std::vector<RtaMessage> out;
  out.reserve(v.size());
  for (const auto& m : v) out.push_back(m.rta);
  return out;
}

json num_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

}  // namespace

void frame_times(SetMessage& m, const BusConfig& bus) {
  Frame f;
  f.id = m.rta.key & (m.extended ? kCanEffMask : kCanSffMask);
  f.extended = m.extended;
  f.fd = m.fd;
  f.fd_flags = m.fd && m.brs ? kCanFdBrs : 0;
  f.len = static_cast<std::uint8_t>(m.len);
  f.dlc = m.fd ? fd_len_to_dlc(f.len) : f.len;
  m.worst = worst_frame_bits(f);
  m.rta.C_us = frame_time_s(m.worst, f, bus) * 1e6;
  // No stuff bits at all: the shortest this frame can be on the bus.
  FrameBits best = m.worst;
  if (!m.fd) {
    best.arbitration = m.worst.arbitration - m.worst.stuff;
  } else {
    const unsigned arb_fixed =
        (m.extended ? 33u : 17u) + 12u;  // SOF..BRS, ACK, ACK delimiter, EOF, IFS
    const unsigned stuff_arb = m.worst.arbitration - arb_fixed;
    best.arbitration = arb_fixed;
    best.data = m.worst.data - (m.worst.stuff - stuff_arb);
  }
  best.stuff = 0;
  m.C_best_us = frame_time_s(best, f, bus) * 1e6;
}

std::pair<std::uint32_t, double> parse_id_value(const std::string& text,
                                                const std::string& option) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size())
    throw ScheduleInputError(option + ": '" + text + "' is not ID=MICROSECONDS");
  std::uint32_t key = 0;
  try {
    key = parse_id_key(text.substr(0, eq));
  } catch (const std::exception&) {
    throw ScheduleInputError(option + ": '" + text.substr(0, eq) +
                             "' is not a CAN ID (hexadecimal, e.g. 0x101)");
  }
  double v = 0.0;
  std::size_t used = 0;
  const std::string num = text.substr(eq + 1);
  try {
    v = std::stod(num, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != num.size() || !std::isfinite(v))
    throw ScheduleInputError(option + ": '" + num + "' is not a number of microseconds");
  return {key, v};
}

ErrorModel parse_error_model(const std::string& text) {
  ErrorModel e;
  std::size_t pos = 0;
  bool have_interval = false;
  while (pos <= text.size()) {
    const std::size_t comma = text.find(',', pos);
    const std::string part =
        text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    pos = comma == std::string::npos ? text.size() + 1 : comma + 1;
    const auto eq = part.find('=');
    const std::string k = part.substr(0, eq),
                      v = eq == std::string::npos ? "" : part.substr(eq + 1);
    double x = 0.0;
    std::size_t used = 0;
    try {
      x = std::stod(v, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (eq == std::string::npos || used != v.size() || !std::isfinite(x))
      throw ScheduleInputError("--error-model: '" + text +
                               "' is not sporadic=T_ERROR_US[,burst=N]");
    if (k == "sporadic") {
      if (!(x > 0.0))
        throw ScheduleInputError("--error-model: sporadic=T_ERROR_US must be > 0 microseconds");
      e.interval_us = x;
      have_interval = true;
    } else if (k == "burst") {
      if (x < 1 || x > 1000 || x != std::floor(x))
        throw ScheduleInputError("--error-model: burst=N must be an integer in 1..1000");
      e.burst = static_cast<unsigned>(x);
    } else {
      throw ScheduleInputError("--error-model: unknown key '" + k +
                               "' (sporadic=T_ERROR_US[,burst=N])");
    }
  }
  if (!have_interval) throw ScheduleInputError("--error-model: sporadic=T_ERROR_US is required");
  return e;
}

MessageSet build_message_set(const Dbc& dbc, const DbcAttributes& attrs, const ScheduleOptions& opt,
                             const json* log) {
  MessageSet set;
  std::set<std::uint32_t> known;
  std::vector<std::string> no_period;
  for (const Message& dm : dbc.messages) {
    const std::uint32_t key = dm.key();
    if (!known.insert(key).second)
      throw ScheduleInputError("DBC: message " + key_text(key) + " defined twice");
    SetMessage m;
    m.rta.key = key;
    m.rta.name = dm.name;
    m.extended = dm.extended;
    m.fd = is_fd_format(attrs.message_value("VFrameFormat", key));
    const auto brs = attrs.message_value("CANFD_BRS", key);
    bool brs_off = false;  // ENUM "0","1" resolves to text; an INT to a number
    if (brs) brs_off = !brs->text.empty() ? brs->text == "0" : brs->number == 0.0;
    m.brs = m.fd && opt.bus.data_rate() > opt.bus.bitrate && !brs_off;
    if (!m.fd && dm.dlc > 8)
      throw ScheduleInputError(fmt::format(
          "DBC: message {} ({}) has {} bytes: more than 8 needs CAN FD (VFrameFormat ..._FD)",
          dm.name, key_text(key), dm.dlc));
    m.len = m.fd ? fd_dlc_to_len(fd_len_to_dlc(static_cast<std::uint8_t>(dm.dlc))) : dm.dlc;
    m.control = attr_true(attrs.message_value(opt.control_attribute, key));
    const auto cyc = attrs.message_value(opt.cycle_attribute, key);
    const double dbc_period_us =
        (cyc && !cyc->is_text && cyc->number > 0) ? cyc->number * 1000.0 : 0.0;
    const json* lj = log_id(log, key);
    if (auto it = opt.min_interarrival_us.find(key); it != opt.min_interarrival_us.end()) {
      m.rta.T_us = it->second;
      m.period_source = "--min-interarrival";
      if (dbc_period_us > 0)
        set.warnings.push_back(
            fmt::format("{} {}: --min-interarrival {} us replaces GenMsgCycleTime {} ms",
                        key_text(key), dm.name, it->second, dbc_period_us / 1000.0));
    } else if (m.control && opt.control_rate_hz) {
      m.rta.T_us = 1e6 / *opt.control_rate_hz;
      m.period_source = "--control-rate";
    } else if (opt.periods_from_log && lj && lj->value("count", 0) >= 2 &&
               (*lj)["jitter_us"].value("nominal_period_us", 0.0) > 0) {
      m.rta.T_us = (*lj)["jitter_us"]["nominal_period_us"].get<double>();
      m.period_source = "log";
    } else if (dbc_period_us > 0) {
      m.rta.T_us = dbc_period_us;
      m.period_source = opt.periods_from_log
                            ? std::string("GenMsgCycleTime (fewer than 2 frames in the log)")
                            : std::string("GenMsgCycleTime");
    } else {
      std::string why = "no period: no GenMsgCycleTime";
      if (opt.periods_from_log) why += " and fewer than 2 frames in the log";
      why += fmt::format("; give --min-interarrival {}=US to analyse it", key_text(key));
      set.excluded.push_back({key, dm.name, why});
      no_period.push_back(dm.name);
      continue;
    }
    if (auto it = opt.jitter_us.find(key); it != opt.jitter_us.end()) m.rta.J_us = it->second;
    if (auto it = opt.deadline_us.find(key); it != opt.deadline_us.end()) {
      m.rta.D_us = it->second;
      m.deadline_given = true;
    }
    frame_times(m, opt.bus);
    set.messages.push_back(std::move(m));
  }
  // IDs on the bus that the DBC does not describe.
  if (log && log->contains("ids")) {
    for (const auto& [k, j] : (*log)["ids"].items()) {
      const std::uint32_t key = parse_id_key(k);
      if (known.count(key)) continue;
      const auto n = j.value("count", std::uint64_t{0});
      if (opt.periods_from_log && n >= 2 && j["jitter_us"].value("nominal_period_us", 0.0) > 0) {
        SetMessage m;
        m.rta.key = key;
        m.extended = (key & kCanEffFlag) != 0;
        m.fd = j.value("fd", false);
        m.brs = m.fd && opt.bus.data_rate() > opt.bus.bitrate;
        m.len = j["length"].value("max", 8u);
        if (auto it = opt.min_interarrival_us.find(key); it != opt.min_interarrival_us.end()) {
          m.rta.T_us = it->second;
          m.period_source = "--min-interarrival";
        } else {
          m.rta.T_us = j["jitter_us"]["nominal_period_us"].get<double>();
          m.period_source = "log (not in the DBC)";
        }
        if (auto it = opt.jitter_us.find(key); it != opt.jitter_us.end()) m.rta.J_us = it->second;
        if (auto it = opt.deadline_us.find(key); it != opt.deadline_us.end()) {
          m.rta.D_us = it->second;
          m.deadline_given = true;
        }
        frame_times(m, opt.bus);
        set.messages.push_back(std::move(m));
        known.insert(key);
      } else {
        set.warnings.push_back(fmt::format(
            "{} is on the bus ({} frames) but not in the DBC: not analysed{}", key_text(key), n,
            opt.periods_from_log ? "" : " (--periods-from-log includes it)"));
      }
    }
  }
  for (const auto* opt_map : {&opt.min_interarrival_us, &opt.jitter_us, &opt.deadline_us}) {
    const char* name = opt_map == &opt.min_interarrival_us ? "--min-interarrival"
                       : opt_map == &opt.jitter_us         ? "--jitter"
                                                           : "--deadline";
    for (const auto& [key, v] : *opt_map) {
      if (!known.count(key))
        throw ScheduleInputError(
            fmt::format("{}: {} is not a message of the DBC (or the log)", name, key_text(key)));
      const bool bad = opt_map == &opt.jitter_us ? !(v >= 0.0) : !(v > 0.0);
      if (bad)
        throw ScheduleInputError(fmt::format("{}: {} = {} us must be {} 0", name, key_text(key), v,
                                             opt_map == &opt.jitter_us ? ">=" : ">"));
    }
  }
  if (set.messages.empty()) {
    std::string names;
    for (const auto& n : no_period) names += (names.empty() ? "" : ", ") + n;
    throw ScheduleInputError("DBC: no message has a period (" +
                             (names.empty() ? std::string("no messages") : names) +
                             "): give GenMsgCycleTime attributes, --min-interarrival ID=US or "
                             "--log LOG --periods-from-log");
  }
  if (!no_period.empty()) {
    std::string names;
    for (const auto& n : no_period) names += (names.empty() ? "" : ", ") + n;
    set.warnings.push_back("messages without a period are not analysed: " + names);
  }
  std::sort(set.messages.begin(), set.messages.end(), [](const SetMessage& a, const SetMessage& b) {
    return arbitration_rank(a.rta.key) < arbitration_rank(b.rta.key);
  });
  for (const auto& m : set.messages)
    if (m.control)
      set.control_period_us =
          set.control_period_us ? std::min(*set.control_period_us, m.rta.T_us) : m.rta.T_us;
  double cp_max = 0.0;
  for (const auto& m : set.messages)
    if (m.control) cp_max = std::max(cp_max, m.rta.T_us);
  if (set.control_period_us && cp_max > *set.control_period_us * (1 + 1e-6))
    set.warnings.push_back(fmt::format(
        "the control frames' periods differ ({} .. {} us): the control period is the smallest",
        *set.control_period_us, cp_max));
  return set;
}

ControlRateResult max_control_rate(const MessageSet& set, const BusConfig& bus,
                                   const RtaConfig& cfg, FrameFormat fmt_) {
  ControlRateResult out;
  std::vector<SetMessage> v = set.messages;
  double c_control = 0.0;
  bool any = false;
  for (auto& m : v) {
    if (fmt_ == FrameFormat::classic) {
      if (m.len > 8) {
        out.note = fmt::format("{} has {} bytes: no classic frame", key_text(m.rta.key), m.len);
        return out;
      }
      m.fd = m.brs = false;
    } else if (fmt_ == FrameFormat::fd) {
      m.fd = true;
      m.len = fd_dlc_to_len(fd_len_to_dlc(static_cast<std::uint8_t>(m.len)));
      m.brs = bus.data_rate() > bus.bitrate;
    }
    frame_times(m, bus);
    if (m.control) {
      any = true;
      c_control += m.rta.C_us;
    }
  }
  if (!any) {
    out.note =
        "no frame of the set is marked once per control cycle (message attribute "
        "ControlCycleFrame)";
    return out;
  }
  auto ok = [&](double Tc) {
    for (auto& m : v)
      if (m.control) {
        m.rta.T_us = Tc;
        if (!m.deadline_given) m.rta.D_us = 0.0;
      }
    return all_schedulable(response_times(rta_set(v), cfg));
  };
  double max_T = 0.0;
  for (const auto& m : set.messages) max_T = std::max(max_T, m.rta.T_us);
  double hi = std::max(1e7, 10.0 * max_T);
  if (!ok(hi)) {
    out.note =
        "not schedulable at any control rate: a frame misses its deadline even with the control "
        "frames at 0.1 Hz";
    return out;
  }
  double lo = c_control;  // the control frames alone would fill the bus
  if (ok(lo)) {
    out.hz = 1e6 / lo;
    return out;
  }
  for (int i = 0; i < 200 && hi / lo - 1.0 > 1e-10; ++i) {
    const double mid = std::sqrt(lo * hi);
    (ok(mid) ? hi : lo) = mid;
  }
  out.hz = 1e6 / hi;
  return out;
}

json schedule_report(const MessageSet& set, const ScheduleOptions& opt, const json* log,
                     const json* mode) {
  json r;
  r["tool"] = "imptrack-timing schedule";
  r["schema_version"] = 1;
  r["bitrate"] = opt.bus.bitrate;
  r["data_bitrate"] = opt.bus.data_bitrate > 0 ? json(opt.bus.data_bitrate) : json(nullptr);
  const double tau = 1e6 / opt.bus.bitrate;
  r["tau_bit_us"] = tau;
  RtaConfig cfg;
  cfg.tau_bit_us = tau;
  cfg.errors = opt.errors;
  r["error_model"] =
      opt.errors.enabled()
          ? json{{"model", "sporadic"},
                 {"interval_us", opt.errors.interval_us},
                 {"burst", opt.errors.burst},
                 {"overhead_bits", opt.errors.overhead_bits},
                 {"term",
                  "E(t) = (burst + ceil(t / interval) - 1) (31 tau_bit + max C over hep(m))"}}
          : json(nullptr);
  r["assumptions"] = {
      "one bus; non-preemptive fixed priorities by identifier; every node queues its "
      "highest-priority pending frame "
      "(no FIFO queues, no priority inversion in the controllers)",
      "each message queued at most once per T (period or minimum inter-arrival), up to J after its "
      "arrival; releases "
      "independent (no offsets between messages, so request/answer chains are analysed "
      "pessimistically)",
      "worst-case bit stuffing for C; blocking by the longest lower-priority frame; D = T unless "
      "given",
      opt.errors.enabled() ? "errors: the simple sporadic model (see error_model)"
                           : "no errors on the bus (--error-model adds them)"};

  const double t0 = us_now();
  const auto rta = rta_set(set.messages);
  const auto res = response_times(rta, cfg);
  r["analysis_time_us"] = us_now() - t0;

  const json* lat = log && log->contains("latency_us") ? &(*log)["latency_us"] : nullptr;
  const std::uint32_t answer = opt.answer_key.value_or(0x180),
                      request = opt.request_key.value_or(0x101);
  const bool wall_ok = !mode || wall_clock_is_loop_time(*mode);
  const std::string mode_name_s =
      mode ? mode->value("mode", std::string("unknown")) : std::string("unknown");
  const std::string wall_note = fmt::format(
      "wall clock = the simulation's speed ({}): the model's periods are plant time, so wall-clock "
      "periods "
      "and delays do not test it; see the plant-time view",
      mode_name_s);

  json msgs = json::object(), flags = json::array();
  double util = 0.0, util_log = 0.0;
  bool util_log_ok = log != nullptr;
  bool schedulable = true;
  for (std::size_t i = 0; i < set.messages.size(); ++i) {
    const SetMessage& m = set.messages[i];
    const RtaResult& x = res[i];
    json j;
    j["name"] = m.rta.name;
    j["C_us"] = m.rta.C_us;
    j["T_us"] = m.rta.T_us;
    j["J_us"] = m.rta.J_us;
    j["D_us"] = x.D_us;
    j["R_us"] = num_or_null(x.R_us);
    j["slack_us"] = num_or_null(x.slack_us());
    j["schedulable"] = x.schedulable;
    j["B_us"] = x.B_us;
    j["busy_period_us"] = x.bounded ? json(x.busy_period_us) : json(nullptr);
    j["instances"] = x.instances;
    j["worst_instance"] = x.worst_instance;
    j["C_min_us"] = m.C_best_us;
    j["frame"] = {{"format", m.fd ? "fd" : "classic"},
                  {"brs", m.brs},
                  {"bytes", m.len},
                  {"extended", m.extended},
                  {"worst_bits", m.worst.total()},
                  {"worst_bits_arbitration", m.worst.arbitration},
                  {"worst_bits_data", m.worst.data}};
    j["period_source"] = m.period_source;
    j["control_cycle"] = m.control;
    j["utilisation_percent"] = 100.0 * m.rta.C_us / m.rta.T_us;
    util += m.rta.C_us / m.rta.T_us;
    schedulable = schedulable && x.schedulable;
    j["observed_max_latency_us"] = nullptr;
    json mflags = json::array();
    auto flag = [&](const std::string& what, double observed, double bound,
                    const std::string& why) {
      json f = {{"id", key_text(m.rta.key)},
                {"name", m.rta.name},
                {"what", what},
                {"observed_us", observed},
                {"bound_us", num_or_null(bound)},
                {"explanation", why}};
      mflags.push_back(f);
      flags.push_back(f);
    };
    if (log) {
      json ob;
      const json* lj = log_id(log, m.rta.key);
      if (!lj) {
        ob["frames"] = 0;
        ob["note"] = "not in the log";
        util_log_ok = false;
      } else {
        ob["frames"] = (*lj)["count"];
        const auto& p = (*lj)["period_us"];
        ob["period_us"] = {
            {"min", p["min"]}, {"mean", p["mean"]}, {"p50", p["p50"]}, {"max", p["max"]}};
        const auto& jit = (*lj)["jitter_us"];
        ob["nominal_period_us"] = jit["nominal_period_us"];
        const double dev = jit.value("max_abs", 0.0);
        const double dev_bound =
            x.bounded ? x.R_us - m.C_best_us : std::numeric_limits<double>::infinity();
        ob["release_jitter_us"] = dev;
        ob["release_jitter_bound_us"] = num_or_null(dev_bound);
        ob["gaps"] = (*lj)["gaps"];
        ob["lost"] = (*lj)["counter"].is_null() ? json(nullptr) : (*lj)["counter"]["lost"];
        if (jit.value("samples", 0) > 0 && dev > dev_bound)
          flag("period deviation from T (completion-to-completion, gaps excluded)", dev, dev_bound,
               wall_ok ? "the senders' own release jitter is not in the model (J = " +
                             fmt::format("{}", m.rta.J_us) +
                             " us; --jitter ID=US models it): OS scheduling, a loaded host or a VM "
                             "delays the queueing"
                       : wall_note);
        const auto gaps = (*lj).value("gaps", std::uint64_t{0});
        if (gaps > 0)
          flag(fmt::format("{} periods longer than 1.5 T ({} lost by the alive counter)", gaps,
                           ob["lost"].is_null() ? std::string("not checked") : ob["lost"].dump()),
               (*lj)["period_us"].value("max", 0.0), 1.5 * m.rta.T_us,
               wall_ok ? "lost frames or a sender that stalled: the model assumes every instance "
                         "is queued on time"
                       : wall_note);
        // Log stuffing at the model's rate: the mean frame time seen in the log over T.
        const double rate = lj->value("rate_hz", 0.0);
        const double pct = (*log)["bus_load"]["per_id_percent"].value(id_string(m.rta.key), 0.0);
        if (rate > 0) util_log += pct / 100.0 / rate * 1e6 / m.rta.T_us;
        else util_log_ok = false;
      }
      if (m.rta.key == answer && lat && lat->value("count", 0) > 0) {
        const double mx = lat->value("max", 0.0);
        j["observed_max_latency_us"] = mx;
        ob["answer_delay_us"] = {
            {"request", key_text(request)},
            {"count", (*lat)["count"]},
            {"p50", (*lat)["p50"]},
            {"p99", (*lat)["p99"]},
            {"max", mx},
            {"bound",
             "R of the answer: its delay after the request completed, with the responder's "
             "compute time as the answer's queuing jitter J"}};
        if (mx > x.R_us || !x.bounded)
          flag(fmt::format("answer delay after its request {}", key_text(request)), mx, x.R_us,
               wall_ok ? fmt::format("the delay includes the responder's compute time (and any "
                                     "scheduling delay of its OS "
                                     "or VM) from receiving {} to queueing the answer, which the "
                                     "model counts only as "
                                     "the answer's queuing jitter (J = {} us; --jitter {}=US)",
                                     key_text(request), m.rta.J_us, key_text(m.rta.key))
                       : wall_note);
      }
      j["observed"] = ob;
    }
    j["flags"] = mflags;
    msgs[key_text(m.rta.key)] = j;
  }
  r["messages"] = msgs;
  r["schedulable"] = schedulable;
  r["utilisation_percent"] = 100.0 * util;
  r["utilisation_percent_log_stuffing"] = util_log_ok ? json(100.0 * util_log) : json(nullptr);
  json ex = json::array();
  for (const auto& e : set.excluded)
    ex.push_back({{"id", key_text(e.key)}, {"name", e.name}, {"reason", e.reason}});
  r["excluded"] = ex;

  // Highest control rate, as the set is and re-timed as classic and as FD frames.
  const double t1 = us_now();
  json cr;
  const auto as_set = max_control_rate(set, opt.bus, cfg, FrameFormat::as_set);
  const auto classic = max_control_rate(set, opt.bus, cfg, FrameFormat::classic);
  const auto fd = max_control_rate(set, opt.bus, cfg, FrameFormat::fd);
  r["max_rate_search_time_us"] = us_now() - t1;
  r["max_control_rate_hz"] = as_set.hz ? json(*as_set.hz) : json(nullptr);
  json names = json::array();
  for (const auto& m : set.messages)
    if (m.control) names.push_back(key_text(m.rta.key) + " " + m.rta.name);
  cr["control_frames"] = names;
  cr["control_period_us"] = set.control_period_us ? json(*set.control_period_us) : json(nullptr);
  cr["control_rate_hz"] =
      set.control_period_us ? json(1e6 / *set.control_period_us) : json(nullptr);
  cr["as_set_hz"] = as_set.hz ? json(*as_set.hz) : json(nullptr);
  cr["classic_hz"] = classic.hz ? json(*classic.hz) : json(nullptr);
  cr["fd_hz"] = fd.hz ? json(*fd.hz) : json(nullptr);
  cr["fd_brs"] = opt.bus.data_rate() > opt.bus.bitrate;
  cr["fd_data_bitrate"] = opt.bus.data_rate();
  cr["note"] = !as_set.note.empty() ? as_set.note : !classic.note.empty() ? classic.note : fd.note;
  cr["method"] =
      "the control frames' periods (and deadlines unless given) set to 1/rate, the other frames "
      "unchanged; bisection "
      "on the period (response times grow monotonically as it shrinks) to 1e-9 relative";
  r["max_control_rate"] = cr;

  if (log) {
    json o;
    o["error_frames"] = log->value("error_frames", 0);
    o["frames"] = log->value("frames", 0);
    o["duration_s"] = log->value("duration_s", 0.0);
    if (mode) o["mode"] = *mode;
    if (log->value("error_frames", 0) > 0 && !opt.errors.enabled())
      flags.push_back(
          {{"id", "bus"},
           {"name", ""},
           {"what", fmt::format("{} error frames in the log", log->value("error_frames", 0))},
           {"observed_us", nullptr},
           {"bound_us", nullptr},
           {"explanation",
            "the model assumes an error-free bus: --error-model sporadic=US adds errors"}});
    r["observations"] = o;
  } else {
    r["observations"] = nullptr;
  }
  r["flags"] = flags;
  r["warnings"] = set.warnings;
  return r;
}

std::string format_schedule(const json& r) {
  std::string o;
  auto num = [](const json& v, const char* f = "{:.1f}") {
    return v.is_null() ? std::string("inf") : fmt::format(fmt::runtime(f), v.get<double>());
  };
  o += fmt::format("imptrack-timing schedule: {:.0f} bit/s (tau_bit {:.3f} us){}\n",
                   r["bitrate"].get<double>(), r["tau_bit_us"].get<double>(),
                   r["data_bitrate"].is_null()
                       ? std::string()
                       : fmt::format(", data phase {:.0f} bit/s", r["data_bitrate"].get<double>()));
  o += "worst-case response times, Davis, Burns, Bril, Lukkien 2007 (revised analysis); ";
  o += r["error_model"].is_null() ? "no errors\n"
                                  : fmt::format("errors: sporadic every {} us, burst {}\n",
                                                r["error_model"]["interval_us"].get<double>(),
                                                r["error_model"]["burst"].get<unsigned>());
  if (!r["observations"].is_null() && r["observations"].contains("mode"))
    o += format_log_mode(r["observations"]["mode"]);
  o += fmt::format(
      "\n{:<10} {:<12} {:<8} {:>5} {:>9} {:>10} {:>8} {:>10} {:>9} {:>10} {:>10} {:>5} {:>10}\n",
      "id", "name", "format", "bytes", "C us", "T us", "J us", "D us", "B us", "R us", "slack us",
      "ok", "obs max us");
  for (const auto& [key, m] : r["messages"].items()) {
    const auto& f = m["frame"];
    o += fmt::format(
        "{:<10} {:<12} {:<8} {:>5} {:>9.2f} {:>10.1f} {:>8.1f} {:>10.1f} {:>9.2f} {:>10} {:>10} "
        "{:>5} {:>10}\n",
        key, m["name"].get<std::string>(),
        f["format"].get<std::string>() + (f["brs"].get<bool>() ? "+brs" : ""),
        f["bytes"].get<unsigned>(), m["C_us"].get<double>(), m["T_us"].get<double>(),
        m["J_us"].get<double>(), m["D_us"].get<double>(), m["B_us"].get<double>(),
        num(m["R_us"], "{:.2f}"), num(m["slack_us"], "{:.2f}"),
        m["schedulable"].get<bool>() ? "yes" : "NO",
        m["observed_max_latency_us"].is_null() ? std::string("-")
                                               : num(m["observed_max_latency_us"]));
  }
  o += fmt::format("\nset: {}; worst-case utilisation {:.2f} %",
                   r["schedulable"].get<bool>() ? "schedulable" : "NOT schedulable",
                   r["utilisation_percent"].get<double>());
  if (!r["utilisation_percent_log_stuffing"].is_null())
    o += fmt::format(" (with the log's stuffing at these periods: {:.2f} %)",
                     r["utilisation_percent_log_stuffing"].get<double>());
  o += "\n";
  const auto& cr = r["max_control_rate"];
  if (!cr["as_set_hz"].is_null() || !cr["classic_hz"].is_null() || !cr["fd_hz"].is_null()) {
    std::string frames;
    for (const auto& n : cr["control_frames"])
      frames += (frames.empty() ? "" : ", ") + n.get<std::string>();
    o += fmt::format(
        "highest control rate (control frames {}; now {} Hz): {} Hz as the DBC has them, classic "
        "{} Hz, FD{} {} Hz\n",
        frames, num(cr["control_rate_hz"], "{:.2f}"), num(cr["as_set_hz"], "{:.2f}"),
        num(cr["classic_hz"], "{:.2f}"),
        cr["fd_brs"].get<bool>()
            ? fmt::format(" (data phase {:.0f} bit/s)", cr["fd_data_bitrate"].get<double>())
            : std::string(" (no BRS)"),
        num(cr["fd_hz"], "{:.2f}"));
  } else if (!cr["note"].get<std::string>().empty()) {
    o += "highest control rate: " + cr["note"].get<std::string>() + "\n";
  }
  for (const auto& e : r["excluded"])
    o += fmt::format("excluded {} {}: {}\n", e["id"].get<std::string>(),
                     e["name"].get<std::string>(), e["reason"].get<std::string>());
  if (!r["flags"].empty()) {
    o += fmt::format("\n{} observation(s) beyond the model's bound:\n", r["flags"].size());
    for (const auto& f : r["flags"]) {
      o += fmt::format("  {} {}: {}", f["id"].get<std::string>(), f["name"].get<std::string>(),
                       f["what"].get<std::string>());
      if (!f["observed_us"].is_null())
        o += fmt::format(": observed {:.1f} us, bound {}", f["observed_us"].get<double>(),
                         num(f["bound_us"]));
      o += "\n    why: " + f["explanation"].get<std::string>() + "\n";
    }
  }
  for (const auto& w : r["warnings"]) o += "warning: " + w.get<std::string>() + "\n";
  return o;
}

}  // namespace imptrack::timing
