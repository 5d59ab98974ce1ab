// The firmware's parameter set against the spec the plant runs (imptrack-fw-sil --spec,
// imptrack-sil-inprocess --spec): the same orders n and r, rate, delay, SENSOR layout and spec
// name, or a run
// would pair a controller with a plant (or a reference class) it was not designed for.
#pragma once

#include <cmath>
#include <exception>
#include <string>
#include <vector>

#include "imptrack/sil/firmware_setup.hpp"
#include "spec.hpp"  // tools/design: the spec reader (imptrack::spec)

namespace imptrack::sil::firmware {

// Loads the spec at `path`; false with `err` (naming the field) when it cannot be read.
inline bool load_spec(const std::string& path, design::Spec& out, std::string& err) {
  try {
    out = design::load_spec(path);
    return true;
  } catch (const design::SpecError& e) {
    err = "--spec '" + path + "': " + e.what();
  } catch (const std::exception& e) {
    err = "--spec '" + path + "': " + e.what();
  }
  return false;
}

// The SENSOR layout of the spec's plant.states (the plant's, sil/plant/spec_plant.hpp), or null.
inline const protocol::SensorLayout* spec_layout(const design::Spec& s) {
  std::vector<const char*> names;
  for (const std::string& n : s.states) names.push_back(n.c_str());
  return protocol::find_sensor_layout(names.data(), names.size());
}

// Empty when the set `p` was synthesised for spec `s`; else one line naming the first field
// that differs.
inline std::string spec_mismatch(const ParamSet& p, const design::Spec& s) {
  const std::string head = "parameters '" + std::string(p.name) + "' do not match spec '" + s.name +
                           "' (" + s.source + "): ";
  if (s.name != p.spec) {
    return head + "name: the parameters were synthesised for spec '" + p.spec + "'";
  }
  if (s.n() != p.n) {
    return head + "n: the spec has " + std::to_string(s.n()) + " states, the parameters " +
           std::to_string(p.n);
  }
  if (s.r() != p.r) {
    return head + "r: the spec's internal model has order " + std::to_string(s.r()) +
           ", the parameters' " + std::to_string(p.r);
  }
  if (!(std::fabs(s.rate_hz - p.rate_hz) <= 1e-9 * p.rate_hz)) {
    return head + "rate: the spec's target.rate_hz is " + std::to_string(s.rate_hz) +
           " Hz, the parameters' " + std::to_string(p.rate_hz) + " Hz";
  }
  if (const protocol::SensorLayout* l = spec_layout(s);
      l == nullptr || !protocol::same_states(*l, *p.layout)) {
    return head + "plant.states: the parameters' SENSOR layout is '" + p.layout->name +
           "', the spec's states are " +
           (l == nullptr ? "in no layout" : "the layout '" + std::string(l->name) + "'");
  }
  if (s.delay != p.delay) {
    return head + "delay: the spec's target.delay_samples is " + std::to_string(s.delay) +
           ", the parameters' " + std::to_string(p.delay);
  }
  return {};
}

}  // namespace imptrack::sil::firmware
