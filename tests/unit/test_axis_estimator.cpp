// The axis with the estimator stage (output feedback, the shipped observer header): the
// controller acts on the estimate of the measured channels (the SENSOR velocity is not used),
// and the estimator advances with the command the valve holds over the sample.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include <Eigen/Dense>

#include "imptrack/app/axis.hpp"
#include "imptrack/model/hydraulic.hpp"
#include "imptrack/model/linear.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"
#include "imptrack/params/hydraulic_observer_1khz_estimator.hpp"
#include "imptrack/protocol/messages.hpp"

namespace imptrack::app {
namespace {

using namespace protocol;
namespace hp = params::hydraulic_1khz;
namespace he = params::hydraulic_observer_1khz_estimator;
using EstD = StateEstimator<double, double, he::kN, he::kP, he::kM>;
using AxisO = Axis<double, double, 2, EstD>;
using AxisF = Axis<double, double, 2>;

template <class AxisT>
AxisT make(const EstD* est) {
  typename AxisT::Ctrl c;
  EXPECT_EQ(AxisT::Ctrl::create(hp::kDouble, c), ParamCheck::kOk);
  const auto id = Scaling<3, 2>::identity();
  if constexpr (AxisT::kFullState) {
    return AxisT(c, AxisT::make_gains(id), id);
  } else {
    return AxisT(c, AxisT::make_gains(id), id, *est, he::kMeasured, he::kDelaySamples);
  }
}

// A closed loop through frames: the nominal linear plant (exact ZOH, one-sample command delay),
// REFERENCE(k) with the sine and EnableRequest, SENSOR(k) with the plant's state (velocity
// field: `velocity(k, v)`), the axis's COMMAND(k) applied over the next sample.
struct Loop {
  model::Discrete d = model::zoh(model::hydraulic_model(model::kQNominal).a,
                                 model::hydraulic_model(model::kQNominal).b, 1e-3);
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  double u_held = 0.0;
  std::uint8_t counter = 0;

  template <class AxisT, class Vel>
  CommandMsg step(AxisT& axis, long k, Vel velocity) {
    ReferenceMsg r;
    r.counter = counter;
    r.position_ref = ReferenceMsg::kPositionRef.to_raw(0.02 * std::sin(0.2 * 1e-3 * k));
    r.enable_request = true;
    Payload p{};
    encode(r, p);
    axis.receive(ReferenceMsg::kId, p, kFrameLen);
    SensorMsg s;
    s.counter = counter;
    s.position = SensorMsg::kPosition.to_raw(x(0));
    s.velocity = velocity(k, x(1));
    s.pressure = SensorMsg::kPressure.to_raw(x(2));
    encode(s, p);
    Payload out{};
    EXPECT_TRUE(axis.on_frame(SensorMsg::kId, p, kFrameLen, out));
    CommandMsg c;
    EXPECT_EQ(decode(out, kFrameLen, c), DecodeError::kOk);
    x = d.ad * x + d.bd * u_held;
    u_held = CommandMsg::kValveVoltage.to_physical(c.valve_voltage);
    counter = static_cast<std::uint8_t>((counter + 1) % kCounterModulo);
    return c;
  }
};

std::int32_t true_velocity(long, double v) { return SensorMsg::kVelocity.to_raw(v); }

TEST(AxisEstimator, TheSensorVelocityFieldIsNotUsed) {
  EstD est;
  ASSERT_EQ(EstD::create(he::kDouble, est), ParamCheck::kOk);
  AxisO a = make<AxisO>(&est), b = make<AxisO>(&est);
  Loop la, lb;
  long differ_from_true = 0;
  for (long k = 0; k < 3000; ++k) {
    const CommandMsg ca = la.step(a, k, true_velocity);
    // in range (the plausibility check still range-checks the field), otherwise unrelated
    const CommandMsg cb = lb.step(
        b, k, [](long i, double) { return static_cast<std::int32_t>((i * 7919) % 2001 - 1000); });
    ASSERT_EQ(ca.valve_voltage, cb.valve_voltage) << k;
    ASSERT_EQ(ca.state, cb.state) << k;
    differ_from_true += SensorMsg::kVelocity.to_raw(la.x(1)) != (k * 7919) % 2001 - 1000;
  }
  EXPECT_TRUE(a.running());
  EXPECT_GT(differ_from_true, 2900);
  EXPECT_GT(std::abs(la.x(0)), 1e-4);  // the loop moved
}

TEST(AxisEstimator, TheControllerStepsOnTheEstimateWithTheHeldCommand) {
  EstD est;
  ASSERT_EQ(EstD::create(he::kDouble, est), ParamCheck::kOk);
  AxisO a = make<AxisO>(&est);
  Loop l;
  // the stages by hand, on the values the axis decodes (identity scaling: raw * factor)
  EstD e = est;
  Controller<double, double, 3, 2> ctrl;
  ASSERT_EQ((Controller<double, double, 3, 2>::create(hp::kDouble, ctrl)), ParamCheck::kOk);
  bool started = false;
  double held = 0.0;
  for (long k = 0; k < 2000; ++k) {
    const double y[2] = {
        static_cast<double>(SensorMsg::kPosition.to_raw(l.x(0))) * SensorMsg::kPosition.factor,
        static_cast<double>(SensorMsg::kPressure.to_raw(l.x(2))) * SensorMsg::kPressure.factor};
    const double yr = static_cast<double>(ReferenceMsg::kPositionRef.to_raw(
                          0.02 * std::sin(0.2 * 1e-3 * static_cast<double>(k)))) *
                      ReferenceMsg::kPositionRef.factor;
    const CommandMsg c = l.step(a, k, true_velocity);
    if (c.state != ControllerState::kRunning) continue;
    double xh[3];
    if (!started) {  // enable: the estimator reset, the controller bumpless from 0 V
      e.reset();
      e.estimate(y, xh);
      ctrl.enable(xh, 0.0);
      started = true;
    }
    e.estimate(y, xh);
    const auto r = ctrl.step(xh, y[0], yr);
    e.advance(y, held);  // delay 1: the command of the previous sample
    held = r.u;
    ASSERT_EQ(c.valve_voltage, ValueToRaw<double>(1.0 / CommandMsg::kValveVoltage.factor)(r.u))
        << k;
    ASSERT_EQ(a.estimator().state()[0], e.state()[0]) << k;
  }
  EXPECT_TRUE(started);
}

TEST(AxisEstimator, FullStateAxisUsesTheSensorVelocity) {
  AxisF a = make<AxisF>(nullptr), b = make<AxisF>(nullptr);
  Loop la, lb;
  long differ = 0;
  for (long k = 0; k < 3000; ++k) {
    const CommandMsg ca = la.step(a, k, true_velocity);
    const CommandMsg cb = lb.step(b, k, [](long, double) { return std::int32_t{0}; });
    differ += ca.valve_voltage != cb.valve_voltage;
  }
  EXPECT_GT(differ, 100);  // the same change reaches a full-state axis's commands
}

}  // namespace
}  // namespace imptrack::app
