// Closed-loop check of firmware/include/imptrack/params/hydraulic_1khz.hpp (label: design).
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/plant.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"
#include <cmath>
#include <cstdio>
#include <gtest/gtest.h>
using namespace imptrack;
namespace h = params::hydraulic_1khz;
template <class V, class C, class Conv>
void run(const char* name, const ControllerParams<V, C, 3, 2>& p, Conv conv,
         const Scaling<3, 2>& sc) {
  double worst_e = 0, worst_u = 0;
  for (const auto& v : model::box_vertices()) {
    const auto ss = model::hydraulic_model(v.q);
    model::DiscretePlant plant(ss.a, ss.b, ss.d, ss.c, 1e-3, model::SineDisturbance{});
    Controller<V, C, 3, 2> c;
    ASSERT_EQ((Controller<V, C, 3, 2>::create(p, c)), ParamCheck::kOk);
    V x0[3] = {conv(0.0, sc.x[0]), conv(0.0, sc.x[1]), conv(0.0, sc.x[2])};
    c.enable(x0, conv(0.0, sc.u));
    double u_prev = 0, tail = 0, peak_u = 0;
    for (long k = 0; k < 60000; ++k) {
      const double t = k * 1e-3;
      const double yr = 0.02 * std::sin(0.2 * t);
      const auto& x = plant.x();
      V xs[3] = {conv(x(0), sc.x[0]), conv(x(1), sc.x[1]), conv(x(2), sc.x[2])};
      auto out = c.step(xs, conv(plant.y(), sc.y), conv(yr, sc.y));
      double u = to_double(out.u) * sc.u;
      plant.step(u_prev);  // delay 1
      u_prev = u;
      peak_u = std::max(peak_u, std::abs(u));
      if (t >= 50) tail = std::max(tail, std::abs(plant.y() - 0.02 * std::sin(0.2 * (t + 1e-3))));
    }
    worst_e = std::max(worst_e, tail);
    worst_u = std::max(worst_u, peak_u);
  }
  std::printf("%s: worst max|e| last 10 s = %.3g m, peak |u| = %.3g V\n", name, worst_e, worst_u);
  EXPECT_LE(worst_e, 20e-6) << name;
  EXPECT_LE(worst_u, 10.0) << name;
}
// The generated header in the firmware controller (double, float, fixed point) against the exact
// ZOH plant at every vertex, 1 kHz, command applied one sample late, y_r = 0.02 sin(0.2 t),
// F_L = 1000 sin(0.2 t) N, from rest: max |e| over the last 10 s of 60 s <= 20 um, |u| <= 10 V.
TEST(HeaderClosedLoop, AllScalarTypesTrackAtEveryVertex) {
  auto id = Scaling<3, 2>::identity();
  run(
      "double", h::kDouble, [](double v, double) { return v; }, id);
  run(
      "float", h::kFloat, [](double v, double) { return static_cast<float>(v); }, id);
  run(
      "fixed", h::kFixed, [](double v, double s) { return h::FixedValue::from_double(v / s); },
      h::kFixedScaling);
}
