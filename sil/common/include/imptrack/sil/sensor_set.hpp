// The sensor set on the bus: which SENSOR layout (protocol::kSensorLayouts) a run's plant sends
// and its firmware decodes (--sensor-set NAME of imptrack-plant, imptrack-fw-sil,
// imptrack-sil-inprocess and tools/run-sil). The sets of one plant carry the same states at the
// same places and scalings and differ in which signals are present (the hydraulic axis with and
// without a velocity sensor); each set's DBC says which. A firmware parameter set that needs a
// signal its run's sensor set lacks refuses to start (app::FaultCode::kSensorLayout).
#pragma once

#include <string>

#include "imptrack/protocol/messages.hpp"

namespace imptrack::sil {

// "[x_p, v_p, P_L]": a layout's states; an absent signal's state in parentheses.
inline std::string layout_states(const protocol::SensorLayout& l) {
  std::string s = "[";
  for (std::size_t i = 0; i < protocol::kSensorStates; ++i) {
    if (i > 0) s += ", ";
    s += l.x[i].present ? std::string(l.x[i].state) : "(" + std::string(l.x[i].state) + ")";
  }
  return s + "]";
}

// "hydraulic [x_p, v_p, P_L]; hydraulic_position_pressure [x_p, (v_p), P_L]; ..."
inline std::string sensor_set_table() {
  std::string s;
  for (const protocol::SensorLayout* l : protocol::kSensorLayouts) {
    s += (s.empty() ? "" : "; ") + std::string(l->name) + " " + layout_states(*l);
  }
  return s;
}

// The sensor set called `name` for a plant whose states are `plant`'s (its default layout), or
// null with `why` saying what is wrong (unknown name, another plant's states).
inline const protocol::SensorLayout* choose_sensor_set(const std::string& name,
                                                       const protocol::SensorLayout& plant,
                                                       std::string& why) {
  const protocol::SensorLayout* l = protocol::find_sensor_layout_named(name.c_str());
  if (l == nullptr) {
    why = "'" + name + "': unknown sensor set; known: " + sensor_set_table();
    return nullptr;
  }
  if (!protocol::same_states(*l, plant)) {
    why = "'" + name + "' carries the states " + layout_states(*l) + ", the plant's are " +
          layout_states(plant) + " (sensor set '" + plant.name + "')";
    return nullptr;
  }
  return l;
}

}  // namespace imptrack::sil
