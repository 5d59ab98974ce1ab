// The generated firmware parameters (imptrack/params/hydraulic_1khz.hpp, from imptrack-design
// synthesize --rate 1000 --delay 1 on the shipped spec) in the in-process closed loop at 1 kHz
// with one sample of delay, at the nominal q and every vertex of the box, in double, float and
// fixed point. With bus_quantisation the measurements, reference and command pass through the
// codec's resolution: the difference between the two runs is the protocol's quantisation
// budget, printed per scenario.
#include <algorithm>
#include <cstdio>

#include <gtest/gtest.h>

#include "imptrack/controller.hpp"
#include "imptrack/model/closed_loop.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"

namespace imptrack {
namespace {

namespace hp = params::hydraulic_1khz;

constexpr double kRequirementM = 20e-6;  // 0.1 % of the 20 mm amplitude (SIL requirement)
constexpr double kVoltageLimitV = 10.0;

std::vector<model::Scenario> scenarios() {
  auto s = model::named_scenarios("nominal");
  for (const auto& v : model::box_vertices()) s.push_back(v);
  return s;
}

template <typename V, typename C>
model::LoopResult run(const ControllerParams<V, C, 3, 2>& p, const Scaling<3, 2>& s,
                      const model::Q& q, bool quantise) {
  Controller<V, C, 3, 2> c;
  EXPECT_EQ((Controller<V, C, 3, 2>::create(p, c)), ParamCheck::kOk);
  model::LoopSpec spec;
  spec.q = q;
  spec.rate_hz = hp::kRateHz;
  spec.delay_samples = hp::kDelaySamples;
  spec.duration_s = 60.0;
  spec.bus_quantisation = quantise;
  return model::run_closed_loop(c, spec, s);
}

TEST(GeneratedDesign, HeaderIsFor1kHzWithOneSampleDelay) {
  EXPECT_EQ(hp::kRateHz, 1000.0);
  EXPECT_EQ(hp::kDelaySamples, 1);
  EXPECT_EQ(hp::kN, 3u);
  EXPECT_EQ(hp::kR, 2u);
}

TEST(GeneratedDesign, TracksAtEveryVertexInDoubleWithAndWithoutBusQuantisation) {
  const auto id = Scaling<3, 2>::identity();
  double worst_exact = 0, worst_bus = 0;
  for (const auto& sc : scenarios()) {
    const auto exact = run(hp::kDouble, id, sc.q, false);
    const auto bus = run(hp::kDouble, id, sc.q, true);
    std::printf("%-8s exact max|e| %.3e m  with bus quantisation %.3e m  peak|u| %.3f V\n",
                sc.name.c_str(), exact.max_abs_error_window, bus.max_abs_error_window,
                bus.peak_abs_u);
    EXPECT_LE(exact.max_abs_error_window, kRequirementM) << sc.name;
    EXPECT_LE(bus.max_abs_error_window, kRequirementM) << sc.name;
    EXPECT_LE(bus.peak_abs_u, kVoltageLimitV) << sc.name;
    worst_exact = std::max(worst_exact, exact.max_abs_error_window);
    worst_bus = std::max(worst_bus, bus.max_abs_error_window);
  }
  std::printf("worst: exact %.3e m, with bus quantisation %.3e m (requirement %.0e m)\n",
              worst_exact, worst_bus, kRequirementM);
}

TEST(GeneratedDesign, FloatAndFixedBuildsTrackAtEveryVertex) {
  for (const auto& sc : scenarios()) {
    const auto f = run(hp::kFloat, Scaling<3, 2>::identity(), sc.q, true);
    const auto x = run(hp::kFixed, hp::kFixedScaling, sc.q, true);
    std::printf("%-8s float %.3e m  fixed %.3e m\n", sc.name.c_str(), f.max_abs_error_window,
                x.max_abs_error_window);
    EXPECT_LE(f.max_abs_error_window, kRequirementM) << sc.name;
    EXPECT_LE(x.max_abs_error_window, kRequirementM) << sc.name;
    EXPECT_LE(x.peak_abs_u, kVoltageLimitV) << sc.name;
  }
}

}  // namespace
}  // namespace imptrack
