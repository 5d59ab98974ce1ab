// E2E receiver: every check result, and the NODATA -> INIT -> VALID <-> INVALID machine.
#include "imptrack/protocol/e2e.hpp"

#include <gtest/gtest.h>

namespace imptrack::protocol {
namespace {

constexpr auto kOkFrame = DecodeError::kOk;

TEST(E2ECheck, ClassifiesCounterSteps) {
  E2EReceiver rx;
  EXPECT_EQ(rx.check(true, kOkFrame, 5), E2ECheck::kOk);  // first frame: no history
  EXPECT_EQ(rx.check(true, kOkFrame, 6), E2ECheck::kOk);
  EXPECT_EQ(rx.check(true, kOkFrame, 6), E2ECheck::kRepeated);
  EXPECT_EQ(rx.check(true, kOkFrame, 8), E2ECheck::kOkSomeLost);  // one lost (max_delta 2)
  EXPECT_EQ(rx.check(true, kOkFrame, 12), E2ECheck::kWrongSequence);
  EXPECT_EQ(rx.check(true, kOkFrame, 13), E2ECheck::kOk);  // re-synchronised
  EXPECT_EQ(rx.check(false, kOkFrame, 0), E2ECheck::kNoNewData);
  EXPECT_EQ(rx.check(true, DecodeError::kCrcError, 14), E2ECheck::kCrcError);
  EXPECT_EQ(rx.check(true, DecodeError::kWrongLength, 14), E2ECheck::kCrcError);
  EXPECT_EQ(rx.check(true, kOkFrame, 14), E2ECheck::kOk);  // corrupted frames do not resync
}

TEST(E2ECheck, CounterWrapsModulo16) {
  E2EReceiver rx;
  rx.check(true, kOkFrame, 15);
  EXPECT_EQ(rx.check(true, kOkFrame, 0), E2ECheck::kOk);
  EXPECT_EQ(rx.check(true, kOkFrame, 2), E2ECheck::kOkSomeLost);
  EXPECT_EQ(rx.check(true, kOkFrame, 1), E2ECheck::kWrongSequence);  // backwards
}

TEST(E2EStateMachine, NoDataUntilAGoodFrameThenInitThenValid) {
  E2EReceiver rx;
  EXPECT_EQ(rx.state(), E2EState::kNoData);
  rx.check(false, kOkFrame, 0);
  rx.check(true, DecodeError::kCrcError, 0);
  EXPECT_EQ(rx.state(), E2EState::kNoData);
  rx.check(true, kOkFrame, 0);
  EXPECT_EQ(rx.state(), E2EState::kInit);
  rx.check(true, kOkFrame, 1);
  EXPECT_EQ(rx.state(), E2EState::kValid);  // min_ok_init = 2
  EXPECT_TRUE(rx.valid());
}

TEST(E2EStateMachine, OneBadCycleInTheWindowIsToleratedTwoAreNot) {
  E2EReceiver rx;
  std::uint8_t c = 0;
  for (int i = 0; i < 6; ++i) rx.check(true, kOkFrame, c++);
  ASSERT_TRUE(rx.valid());
  rx.check(false, kOkFrame, 0);  // one lost cycle
  EXPECT_TRUE(rx.valid());
  rx.check(true, kOkFrame, static_cast<std::uint8_t>((c += 1) % 16));  // OK_SOME_LOST
  EXPECT_TRUE(rx.valid());
  rx.check(false, kOkFrame, 0);
  rx.check(false, kOkFrame, 0);  // two errors in the window of 4
  EXPECT_EQ(rx.state(), E2EState::kInvalid);
  EXPECT_EQ(rx.errors_in_window(), 3);
}

TEST(E2EStateMachine, RecoversToValidAfterAClearWindow) {
  E2EReceiver rx;
  std::uint8_t c = 0;
  for (int i = 0; i < 4; ++i) rx.check(true, kOkFrame, c++);
  for (int i = 0; i < 5; ++i) rx.check(true, DecodeError::kCrcError, 0);
  ASSERT_EQ(rx.state(), E2EState::kInvalid);
  int cycles = 0;
  while (!rx.valid() && cycles < 20) {
    rx.check(true, kOkFrame, static_cast<std::uint8_t>(c++ % 16));
    ++cycles;
  }
  // Corrupted frames do not move the counter, so the next good frame is OK; INVALID -> VALID
  // needs a window of 4 without error: 4 cycles.
  EXPECT_EQ(cycles, 4);
  EXPECT_TRUE(rx.valid());
}

TEST(E2EConfig, RejectsNonsense) {
  EXPECT_TRUE(E2EConfig{}.valid());
  E2EConfig c;
  c.window = 0;
  EXPECT_FALSE(c.valid());
  c = {};
  c.window = 17;
  EXPECT_FALSE(c.valid());
  c = {};
  c.max_delta = 16;
  EXPECT_FALSE(c.valid());
}

}  // namespace
}  // namespace imptrack::protocol
