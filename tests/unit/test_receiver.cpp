// The axis's receiver stage: decode on arrival, one E2E check per cycle of the newest frame,
// the frames lost before a sample (SENSOR) and the reference in force (REFERENCE).
#include "imptrack/app/receiver.hpp"

#include <gtest/gtest.h>

#include "imptrack/protocol/messages.hpp"

namespace imptrack::app {
namespace {

using namespace protocol;

// Payload is an array: frames travel in a struct.
struct Frame {
  Payload b;
};
Frame sensor_frame(std::uint8_t counter, std::int32_t position) {
  SensorMsg s;
  s.counter = counter;
  s.position = position;
  s.velocity = 3;
  s.pressure = -4;
  Frame f{};
  encode(s, f.b);
  return f;
}

using RefFrame = Frame;
RefFrame reference_frame(std::uint8_t counter, std::int32_t position_ref, bool enable) {
  ReferenceMsg r;
  r.counter = counter;
  r.position_ref = position_ref;
  r.enable_request = enable;
  RefFrame f{};
  encode(r, f.b);
  return f;
}

TEST(Receiver, ClassifiesEveryE2EResult) {
  using C = E2ECheck;
  EXPECT_TRUE(is_new_sample(C::kOk));
  EXPECT_TRUE(is_new_sample(C::kOkSomeLost));
  EXPECT_TRUE(is_new_sample(C::kWrongSequence));
  EXPECT_FALSE(is_new_sample(C::kRepeated));
  EXPECT_FALSE(is_new_sample(C::kCrcError));
  EXPECT_FALSE(is_new_sample(C::kNoNewData));
  EXPECT_TRUE(arrived_intact(C::kOk));
  EXPECT_TRUE(arrived_intact(C::kOkSomeLost));
  EXPECT_TRUE(arrived_intact(C::kWrongSequence));
  EXPECT_TRUE(arrived_intact(C::kRepeated));
  EXPECT_FALSE(arrived_intact(C::kCrcError));
  EXPECT_FALSE(arrived_intact(C::kNoNewData));
}

TEST(Receiver, DecodesOnArrivalAndChecksOncePerCycle) {
  SensorReceiver rx{E2EConfig{}};
  EXPECT_EQ(rx.state(), E2EState::kNoData);
  EXPECT_EQ(rx.check(), E2ECheck::kNoNewData);  // nothing arrived
  const Frame f0 = sensor_frame(0, 100);
  EXPECT_EQ(rx.receive(f0.b, kFrameLen), DecodeError::kOk);
  EXPECT_EQ(rx.latest().position, 100);  // decoded at once
  EXPECT_EQ(rx.check(), E2ECheck::kOk);
  EXPECT_EQ(rx.state(), E2EState::kInit);
  EXPECT_EQ(rx.check(), E2ECheck::kNoNewData);  // the pending frame was consumed
  // The empty cycle is an error in the E2E window: INIT needs a window of clean cycles (4).
  for (std::uint8_t k = 1; k <= 4; ++k) {
    EXPECT_FALSE(rx.valid()) << int{k};
    const Frame f = sensor_frame(k, 100 + k);
    rx.receive(f.b, kFrameLen);
    EXPECT_EQ(rx.check(), E2ECheck::kOk);
  }
  EXPECT_TRUE(rx.valid());
  EXPECT_EQ(rx.latest().counter, 4);
  EXPECT_EQ(rx.latest().position, 104);
  EXPECT_EQ(rx.latest().velocity, 3);
  EXPECT_EQ(rx.latest().pressure, -4);
}

TEST(Receiver, CorruptedOrShortFrameIsReportedAndKeepsTheLatestMessage) {
  SensorReceiver rx{E2EConfig{}};
  const Frame good = sensor_frame(5, 500);
  rx.receive(good.b, kFrameLen);
  EXPECT_EQ(rx.check(), E2ECheck::kOk);
  Frame bad = sensor_frame(6, 600);
  bad.b[4] ^= 0x01;
  EXPECT_EQ(rx.receive(bad.b, kFrameLen), DecodeError::kCrcError);
  EXPECT_EQ(rx.latest().position, 500);
  EXPECT_EQ(rx.check(), E2ECheck::kCrcError);
  const Frame good6 = sensor_frame(6, 600);
  EXPECT_EQ(rx.receive(good6.b, 7), DecodeError::kWrongLength);
  EXPECT_EQ(rx.receive(nullptr, kFrameLen), DecodeError::kWrongLength);
  EXPECT_EQ(rx.check(), E2ECheck::kCrcError);
  EXPECT_EQ(rx.latest().position, 500);
}

TEST(Receiver, TheNewestFrameOfThePeriodCounts) {
  SensorReceiver rx{E2EConfig{}};
  // A good frame, then a corrupted one in the same period: the period is a CRC error (the E2E
  // check sees the newest frame), but the good frame's content is the latest message.
  const Frame a = sensor_frame(0, 10);
  rx.receive(a.b, kFrameLen);
  Frame b = sensor_frame(1, 11);
  b.b[2] ^= 0x80;
  rx.receive(b.b, kFrameLen);
  EXPECT_EQ(rx.check(), E2ECheck::kCrcError);
  EXPECT_EQ(rx.latest().position, 10);
  // Two good frames in one period: the second one is checked, the first is simply replaced.
  const Frame c = sensor_frame(1, 11), d = sensor_frame(2, 12);
  rx.receive(c.b, kFrameLen);
  rx.receive(d.b, kFrameLen);
  EXPECT_EQ(rx.check(), E2ECheck::kOk);  // first accepted frame: no history yet
  EXPECT_EQ(rx.latest().counter, 2);
}

TEST(Receiver, CountsTheFramesLostBeforeASample) {
  SensorReceiver rx{E2EConfig{}};  // max_delta 2
  std::uint8_t k = 14;
  auto send = [&](std::uint8_t counter) {
    const Frame f = sensor_frame(counter, 0);
    rx.receive(f.b, kFrameLen);
    return rx.check();
  };
  EXPECT_EQ(send(k), E2ECheck::kOk);
  EXPECT_EQ(send(0), E2ECheck::kOkSomeLost);  // 15 lost, across the wrap
  EXPECT_EQ(rx.lost(), 1);
  EXPECT_EQ(send(1), E2ECheck::kOk);
  EXPECT_EQ(rx.lost(), 1);  // kept until the next gap: only read with OK_SOME_LOST
  EXPECT_EQ(send(6), E2ECheck::kWrongSequence);
  EXPECT_EQ(rx.lost(), 4);  // 2, 3, 4, 5
  EXPECT_EQ(send(6), E2ECheck::kRepeated);
  // A corrupted frame does not move the counter the next gap is measured from.
  Frame bad = sensor_frame(7, 0);
  bad.b[1] ^= 0x04;
  rx.receive(bad.b, kFrameLen);
  EXPECT_EQ(rx.check(), E2ECheck::kCrcError);
  EXPECT_EQ(rx.check(), E2ECheck::kNoNewData);
  EXPECT_EQ(send(8), E2ECheck::kOkSomeLost);
  EXPECT_EQ(rx.lost(), 1);  // 7, measured from 6
}

TEST(Receiver, ReferenceInForceChangesOnlyAtACycleWhoseNewestFrameDecoded) {
  ReferenceReceiver rx{E2EConfig{}};
  EXPECT_FALSE(rx.has_held());
  const RefFrame f0 = reference_frame(0, 1000, true);
  rx.receive(f0.b, kFrameLen);
  EXPECT_FALSE(rx.has_held());  // not before the cycle
  EXPECT_EQ(rx.check(), E2ECheck::kOk);
  ASSERT_TRUE(rx.has_held());
  EXPECT_EQ(rx.held().position_ref, 1000);
  EXPECT_TRUE(rx.held().enable_request);
  // No frame: the reference stays in force.
  EXPECT_EQ(rx.check(), E2ECheck::kNoNewData);
  EXPECT_EQ(rx.held().position_ref, 1000);
  // A good frame then a corrupted one in the same period: the period failed, the good frame is
  // not taken into force.
  const RefFrame f1 = reference_frame(1, 2000, false);
  rx.receive(f1.b, kFrameLen);
  RefFrame f2 = reference_frame(2, 3000, false);
  f2.b[5] ^= 0x20;
  rx.receive(f2.b, kFrameLen);
  EXPECT_EQ(rx.check(), E2ECheck::kCrcError);
  EXPECT_EQ(rx.held().position_ref, 1000);
  EXPECT_TRUE(rx.held().enable_request);
  EXPECT_EQ(rx.latest().position_ref, 2000);
  // The frame that was not taken, sent again: it is in force now.
  rx.receive(f1.b, kFrameLen);
  EXPECT_EQ(rx.check(), E2ECheck::kOk);
  EXPECT_EQ(rx.held().position_ref, 2000);
  EXPECT_FALSE(rx.held().enable_request);
  EXPECT_EQ(rx.held().counter, 1);
  // A repeated counter that decoded is taken too: the E2E window, not this stage, judges it.
  const RefFrame again = reference_frame(1, 2500, true);
  rx.receive(again.b, kFrameLen);
  EXPECT_EQ(rx.check(), E2ECheck::kRepeated);
  EXPECT_EQ(rx.held().position_ref, 2500);
  EXPECT_TRUE(rx.held().enable_request);
}

// The stage is usable in constant expressions (constexpr-friendly firmware code).
constexpr bool constexpr_flow() {
  SensorReceiver rx{E2EConfig{}};
  SensorMsg s;
  s.counter = 3;
  s.position = 42;
  Payload p{};
  encode(s, p);
  if (rx.receive(p, kFrameLen) != DecodeError::kOk) return false;
  return rx.check() == E2ECheck::kOk && rx.latest().position == 42 &&
         rx.check() == E2ECheck::kNoNewData;
}
static_assert(constexpr_flow());

}  // namespace
}  // namespace imptrack::app
