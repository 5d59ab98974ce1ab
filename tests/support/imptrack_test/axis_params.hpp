// A small, hand-made hydraulic-sized parameter set (physical units, 1 kHz-like internal model)
// for tests and fuzz targets that exercise the axis application without the generated header.
#pragma once

#include "imptrack/controller.hpp"

namespace imptrack::test {

inline ControllerParams<double, double, 3, 2> axis_params() {
  ControllerParams<double, double, 3, 2> p{};
  p.phi[0][0] = 1.0;
  p.phi[0][1] = 1e-3;
  p.phi[1][0] = -4e-5;
  p.phi[1][1] = 1.0;
  p.gamma[0] = -0.07;
  p.gamma[1] = -0.14;
  p.c_c[0] = 1.0;
  p.f2[0] = -35.0;
  p.f2[1] = -1.7;
  p.f2[2] = -8e-7;
  p.u_min = -10.0;
  p.u_max = 10.0;
  return p;
}

}  // namespace imptrack::test
