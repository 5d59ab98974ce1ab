// The electro-hydraulic actuator of the paper (eqs. 20-24, Tables 1-2; docs/conventions.md).
// State x = [x_p (m), v_p (m/s), P_L (Pa)], input u = valve voltage (V), disturbance w = F_L (N),
// output y = x_p. Host only (Eigen).
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Dense>

namespace imptrack::model {

// Table 1 (SI units).
struct HydraulicConstants {
  double volume = 468.0 / (100.0 * 100.0 * 100.0);  // V, m^3
  double area = 633.0 / (1000.0 * 1000.0);          // A, m^2
  double damping = 1000.0;                          // b, N s/m
  double mass = 12.0;                               // m, kg
  double spool_gain = 0.0406e-3;                    // k_v, m/V
};

// The uncertain parameters q (Table 2).
struct Q {
  double beta;  // q1, effective bulk modulus, Pa
  double ktp;   // q2, total flow-pressure coefficient, m^3/(Pa s)
  double kf;    // q3, servo valve gain, m^2/s
};

struct QBox {
  Q lo{550e6, 0.0, 1.02};
  Q hi{895e6, 9.5e-11, 1.76};
  [[nodiscard]] bool contains(const Q& q) const;
};

inline constexpr Q kQMin{550e6, 0.0, 1.02};
inline constexpr Q kQNominal{689e6, 0.0, 1.02};  // the paper's "intermediate" value
inline constexpr Q kQMax{895e6, 9.5e-11, 1.76};

struct Scenario {
  std::string name;
  Q q;
};

// The 8 corners of the box, named v0..v7 (bit 0: beta, bit 1: ktp, bit 2: kf; 1 = max).
[[nodiscard]] std::vector<Scenario> box_vertices(const QBox& box = {});

// "min", "nominal", "max", "vertices", or a vertex name; empty result for an unknown name.
[[nodiscard]] std::vector<Scenario> named_scenarios(std::string_view name);

struct StateSpace {
  Eigen::Matrix3d a;
  Eigen::Vector3d b;  // input (valve voltage)
  Eigen::Vector3d d;  // disturbance (load force)
  Eigen::RowVector3d c;
};

[[nodiscard]] StateSpace hydraulic_model(const Q& q, const HydraulicConstants& k = {});

}  // namespace imptrack::model
