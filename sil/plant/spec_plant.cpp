// The plant of a design spec (spec_plant.hpp).
#include "spec_plant.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "imptrack/protocol/messages.hpp"

namespace imptrack::plant {

namespace {

std::string number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

Eigen::VectorXd to_eigen(const std::vector<double>& v) {
  Eigen::VectorXd e(static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) e(static_cast<Eigen::Index>(i)) = v[i];
  return e;
}

model::DiscretePlant discretise(const design::Spec& s, const std::vector<double>& q,
                                double period_s) {
  const design::PlantAt p = design::plant_at(s, s.to_t(q));
  return model::DiscretePlant(p.a, p.b, p.d, p.c, period_s, disturbance_exosystem(s));
}

}  // namespace

const protocol::SensorLayout* spec_sensor_layout(const design::Spec& s) {
  std::vector<const char*> names;
  for (const std::string& n : s.states) names.push_back(n.c_str());
  return protocol::find_sensor_layout(names.data(), names.size());
}

std::string spec_sensor_problem(const design::Spec& s) {
  const std::string head = "spec '" + s.name + "' (" + s.source + "): ";
  if (s.n() != 3) {
    return head + "plant.states: the SENSOR frame carries 3 states, the spec has " +
           std::to_string(s.n());
  }
  const protocol::SensorLayout* layout = spec_sensor_layout(s);
  if (layout == nullptr) {
    std::string known;
    for (const protocol::SensorLayout* l : protocol::kSensorLayouts) {
      known += std::string(known.empty() ? "" : "; ") + l->name + ": [" + l->x[0].state + ", " +
               l->x[1].state + ", " + l->x[2].state + "]";
    }
    return head + "plant.states [" + s.states[0] + ", " + s.states[1] + ", " + s.states[2] +
           "]: no SENSOR layout carries these states (" + known + ")";
  }
  // y = x_0 for every q: c constant [1 0 0].
  const double want[3] = {1.0, 0.0, 0.0};
  for (std::size_t i = 0; i < 3; ++i) {
    if (!s.c[i].is_constant() || s.c[i].constant_term().lower() != want[i] ||
        s.c[i].constant_term().upper() != want[i]) {
      return head + "plant.c[" + std::to_string(i) + "]: the firmware measures y = " + s.states[0] +
             ", so c must be [1, 0, 0]";
    }
  }
  // The position the SENSOR frame can carry: a reference beyond it cannot be tracked on the bus.
  const protocol::SensorSignal& pos = layout->x[0];
  const double range = pos.signal.max_physical();
  if (!s.ref_class.x0.empty() && !(std::fabs(s.ref_class.x0[0]) <= range)) {
    return head + "reference: y_r(0) = " + number(s.ref_class.x0[0]) + " " + pos.unit +
           " is beyond the SENSOR frame's position range +-" + number(range) + " " + pos.unit;
  }
  return {};
}

bool spec_named_point(const design::Spec& s, const std::string& name, SpecPoint& p) {
  p.name = name;
  p.q.clear();
  if (name == "nominal") {
    for (const design::Param& par : s.params) p.q.push_back(par.nominal);
    return true;
  }
  for (const SpecPoint& v : spec_vertices(s)) {
    if (v.name == name) {
      p = v;
      return true;
    }
  }
  return false;
}

std::vector<SpecPoint> spec_vertices(const design::Spec& s) {
  std::vector<SpecPoint> out;
  const std::size_t count = std::size_t{1} << s.l();
  for (std::size_t i = 0; i < count; ++i) {
    SpecPoint p;
    p.name = "v";
    p.name += std::to_string(i);
    for (std::size_t j = 0; j < s.l(); ++j) {
      p.q.push_back((i >> j) & 1u ? s.params[j].hi : s.params[j].lo);
    }
    out.push_back(p);
  }
  return out;
}

std::string check_spec_q(const design::Spec& s, const std::vector<double>& q) {
  if (q.size() != s.l()) {
    return "q: " + std::to_string(q.size()) + " values for the spec's " + std::to_string(s.l()) +
           " parameters";
  }
  for (std::size_t i = 0; i < q.size(); ++i) {
    const design::Param& p = s.params[i];
    if (!std::isfinite(q[i]) || q[i] < p.lo || q[i] > p.hi) {
      return "q." + p.name + " = " + number(q[i]) + " is outside the spec's box [" + number(p.lo) +
             ", " + number(p.hi) + "]";
    }
  }
  return {};
}

std::string parse_spec_q(const design::Spec& s, const std::string& text, std::vector<double>& q) {
  q.clear();
  for (const design::Param& p : s.params) q.push_back(p.nominal);
  std::vector<bool> given(s.l(), false);
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto eq = item.find('=');
    if (eq == std::string::npos) {
      return "--q: '" + item + "' is not name=value (with --spec, q is given by parameter name)";
    }
    const std::string name = item.substr(0, eq), value = item.substr(eq + 1);
    std::size_t i = 0;
    while (i < s.l() && s.params[i].name != name) ++i;
    if (i == s.l()) {
      std::string known;
      for (const design::Param& p : s.params) known += (known.empty() ? "" : ", ") + p.name;
      return "--q: unknown parameter '" + name + "' (the spec's: " + known + ")";
    }
    if (given[i]) return "--q: parameter '" + name + "' given twice";
    given[i] = true;
    try {
      std::size_t used = 0;
      q[i] = std::stod(value, &used);
      if (used != value.size()) throw std::invalid_argument(value);
    } catch (const std::exception&) {
      return "--q " + name + ": not a number: '" + value + "'";
    }
  }
  if (std::string why = check_spec_q(s, q); !why.empty()) return "--q: " + why;
  return {};
}

model::Exosystem reference_exosystem(const design::Spec& s) {
  return model::Exosystem::companion(to_eigen(s.ref_class.d), to_eigen(s.ref_class.x0));
}

model::Exosystem disturbance_exosystem(const design::Spec& s) {
  return model::Exosystem::companion(to_eigen(s.dist_class.d), to_eigen(s.dist_class.x0));
}

SpecLinearPlant::SpecLinearPlant(const design::Spec& s, const std::vector<double>& q,
                                 double period_s)
    : plant_(discretise(s, q, period_s)) {}

model::Q hydraulic_q(const design::Spec& s, const std::vector<double>& q) {
  const double nan = std::nan("");
  model::Q out{nan, nan, nan};
  for (std::size_t i = 0; i < s.l() && i < q.size(); ++i) {
    if (s.params[i].name == "beta") out.beta = q[i];
    if (s.params[i].name == "ktp") out.ktp = q[i];
    if (s.params[i].name == "kf") out.kf = q[i];
  }
  return out;
}

nlohmann::json spec_json(const design::Spec& s, const SpecPoint& p) {
  nlohmann::json q = nlohmann::json::object();
  for (std::size_t i = 0; i < s.l() && i < p.q.size(); ++i) q[s.params[i].name] = p.q[i];
  return {{"name", s.name},
          {"file", s.source},
          {"q", q},
          {"reference", {{"d", s.ref_class.d}, {"x0", s.ref_class.x0}}},
          {"disturbance", {{"d", s.dist_class.d}, {"x0", s.dist_class.x0}}},
          {"classes", design::class_summary(s)}};
}

}  // namespace imptrack::plant
