// The SIL runtime (sil/common): the ready handshake over a real pipe, the launch options' ranges
// and their one-line refusals (exit 2), what apply_realtime records, the stop flag, payload
// frames and the idle timeout.
#include <fcntl.h>
#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "imptrack/hal/fake_can.hpp"
#include "imptrack/sil/runtime.hpp"

namespace {

using imptrack::sil::LaunchOptions;

// Parses argv with the launch options on a fresh app, as the programs do (parse, then check).
void parse_launch(LaunchOptions& lo, std::vector<std::string> args) {
  const imptrack::sil::Checker ck("test-prog");
  CLI::App app{"test"};
  lo.add_to(app);
  std::vector<char*> argv;
  std::string prog = "test-prog";
  argv.push_back(prog.data());
  for (auto& a : args) argv.push_back(a.data());
  ck.parse(app, static_cast<int>(argv.size()), argv.data());
  lo.check(ck);
}

std::string read_all(int fd) {
  std::string s;
  char buf[64];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n <= 0) break;
    s.append(buf, static_cast<std::size_t>(n));
  }
  return s;
}

TEST(SilRuntime, DefaultsAskForNothing) {
  LaunchOptions lo;
  parse_launch(lo, {});
  EXPECT_EQ(lo.sched_fifo_priority(), 0);
  EXPECT_FALSE(lo.mlockall());
  EXPECT_EQ(lo.ready_fd(), -1);
  const auto r = lo.apply_realtime("test-prog");
  EXPECT_FALSE(r.sched_fifo);
  EXPECT_EQ(r.priority, 0);
  EXPECT_EQ(r.sched_errno, 0);
  EXPECT_FALSE(r.mlockall);
  EXPECT_EQ(r.mlockall_errno, 0);
  lo.signal_ready("test-prog");  // no --ready-fd: nothing to do, no crash
}

TEST(SilRuntime, ReadyLineOverAPipeExactlyOnceThenClosed) {
  int p[2];
  ASSERT_EQ(::pipe(p), 0);
  ASSERT_GE(p[1], 3);
  LaunchOptions lo;
  parse_launch(lo, {"--ready-fd", std::to_string(p[1])});
  EXPECT_EQ(lo.ready_fd(), p[1]);
  lo.signal_ready("test-prog");
  EXPECT_EQ(lo.ready_fd(), -1);
  lo.signal_ready("test-prog");  // a second call writes nothing
  // The write end is closed by signal_ready: the reader sees exactly the line, then EOF.
  EXPECT_EQ(::fcntl(p[1], F_GETFD), -1);
  EXPECT_EQ(read_all(p[0]), "ready\n");
  ::close(p[0]);
}

TEST(SilRuntime, ReadyToAGoneLauncherIsAWarningNotADeath) {
  int p[2];
  ASSERT_EQ(::pipe(p), 0);
  ::close(p[0]);  // the launcher went away: the write gets EPIPE (SIGPIPE ignored for it)
  LaunchOptions lo;
  parse_launch(lo, {"--ready-fd", std::to_string(p[1])});
  testing::internal::CaptureStderr();
  lo.signal_ready("test-prog");
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("test-prog: warning: --ready-fd"), std::string::npos) << err;
  EXPECT_EQ(::fcntl(p[1], F_GETFD), -1);
  // SIGPIPE's disposition is back to what it was (the default).
  struct sigaction now {};
  ::sigaction(SIGPIPE, nullptr, &now);
  EXPECT_EQ(now.sa_handler, SIG_DFL);
}

TEST(SilRuntime, OptionsParsedWithinTheirRanges) {
  int p[2];
  ASSERT_EQ(::pipe(p), 0);
  LaunchOptions lo;
  parse_launch(lo, {"--sched-fifo", "1", "--mlockall", "--ready-fd", std::to_string(p[1])});
  EXPECT_EQ(lo.sched_fifo_priority(), 1);
  EXPECT_TRUE(lo.mlockall());
  LaunchOptions hi;
  parse_launch(hi, {"--sched-fifo", "99"});
  EXPECT_EQ(hi.sched_fifo_priority(), 99);
  ::close(p[0]);
  ::close(p[1]);
}

using SilRuntimeDeathTest = testing::Test;

TEST_F(SilRuntimeDeathTest, SchedFifoOutOfRangeExits2WithOneLine) {
  const char* want = "^test-prog: --sched-fifo must be an integer in \\[1, 99\\], got ";
  for (const char* v : {"0", "100", "-1"}) {
    EXPECT_EXIT(
        {
          LaunchOptions lo;
          parse_launch(lo, {"--sched-fifo", v});
        },
        testing::ExitedWithCode(2), std::string(want) + v + "\n$")
        << v;
  }
  EXPECT_EXIT(
      {
        LaunchOptions lo;
        parse_launch(lo, {"--sched-fifo", "x"});
      },
      testing::ExitedWithCode(2), "^test-prog: .*--sched-fifo.*x.*\\(see --help\\)\n$");
}

TEST_F(SilRuntimeDeathTest, ReadyFdMustBeAnOpenInheritedDescriptorAbove2) {
  for (const char* v : {"0", "1", "2", "-3"}) {
    EXPECT_EXIT(
        {
          LaunchOptions lo;
          parse_launch(lo, {"--ready-fd", v});
        },
        testing::ExitedWithCode(2),
        std::string("^test-prog: --ready-fd must be an integer in \\[3, 2147483647\\], got ") + v +
            "\n$")
        << v;
  }
  // In range but not open: refused before anything runs, not a failed write later.
  // (A high number: a just-closed one would be reused by the death test's own pipe.)
  constexpr int kClosed = 1009;
  ASSERT_EQ(::fcntl(kClosed, F_GETFD), -1);
  EXPECT_EXIT(
      {
        LaunchOptions lo;
        parse_launch(lo, {"--ready-fd", std::to_string(kClosed)});
      },
      testing::ExitedWithCode(2),
      "^test-prog: --ready-fd 1009 is not an open file descriptor .*\n$");
}

// What the kernel grants depends on the privileges the test runs with: either way the report must
// say exactly what happened (granted with errno 0, or refused with the errno and one warning).
// Run in a child, so a granted SCHED_FIFO or memory lock does not outlive the check.
TEST_F(SilRuntimeDeathTest, ApplyRealtimeRecordsWhatWasGrantedOrRefused) {
  EXPECT_EXIT(
      {
        LaunchOptions lo;
#if defined(__SANITIZE_ADDRESS__)
        // mlockall would fault in ASan's shadow memory (terabytes reserved): SCHED_FIFO only.
        parse_launch(lo, {"--sched-fifo", "1"});
#else
        parse_launch(lo, {"--sched-fifo", "1", "--mlockall"});
#endif
        const auto r = lo.apply_realtime("test-prog");
        bool ok = r.priority == 1 && r.sched_fifo == (r.sched_errno == 0);
        if (r.sched_fifo) ok = ok && ::sched_getscheduler(0) == SCHED_FIFO;
        if (lo.mlockall()) {
          ok = ok && r.mlockall == (r.mlockall_errno == 0);
        } else {
          ok = ok && !r.mlockall && r.mlockall_errno == 0;
        }
        const auto j = imptrack::sil::to_json(r);
        ok = ok && j.size() == 5 && j.at("sched_fifo") == r.sched_fifo && j.at("priority") == 1 &&
             j.at("sched_errno") == r.sched_errno && j.at("mlockall") == r.mlockall &&
             j.at("mlockall_errno") == r.mlockall_errno;
        std::exit(ok ? 0 : 1);
      },
      testing::ExitedWithCode(0), "");
}

TEST(SilRuntime, StopFlagSetBySigterm) {
  imptrack::sil::install_stop_handlers();
  EXPECT_FALSE(imptrack::sil::stop_requested());
  ASSERT_EQ(::raise(SIGTERM), 0);  // handled: the test process lives on
  EXPECT_TRUE(imptrack::sil::stop_requested());
}

TEST(SilRuntime, PayloadFrameCarriesTheEightBytes) {
  const imptrack::protocol::Payload p{1, 2, 3, 4, 5, 6, 7, 8};
  const auto f = imptrack::sil::payload_frame(0x101, p);
  EXPECT_EQ(f.id, 0x101u);
  EXPECT_EQ(f.len, 8);
  EXPECT_FALSE(f.extended || f.rtr || f.error);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[static_cast<std::size_t>(i)], p[i]);
}

TEST(SilRuntime, SendPayloadOnAnyCanPort) {
  imptrack::hal::fake::FakeCanBus bus;
  imptrack::hal::fake::FakeCanPort a, b;
  imptrack::hal::CanConfig cfg;
  ASSERT_TRUE(a.open(bus, cfg).ok());
  ASSERT_TRUE(b.open(bus, cfg).ok());
  const imptrack::protocol::Payload p{9, 8, 7, 6, 5, 4, 3, 2};
  ASSERT_TRUE(imptrack::sil::send_payload(a, 0x180, p));
  imptrack::hal::CanFrame f;
  imptrack::hal::RxInfo info;
  ASSERT_TRUE(b.receive(f, info, 0).ok());
  EXPECT_EQ(f, imptrack::sil::payload_frame(0x180, p));
}

TEST(SilRuntime, IdleTimeoutOnTheGivenClock) {
  imptrack::sil::IdleTimeout idle(0.5);
  const std::int64_t t0 = idle.last_ns();
  EXPECT_FALSE(idle.expired(t0 + 500'000'000));
  EXPECT_TRUE(idle.expired(t0 + 500'000'001));
  idle.touch(t0 + 400'000'000);
  EXPECT_FALSE(idle.expired(t0 + 900'000'000));
  EXPECT_TRUE(idle.expired(t0 + 900'000'001));
}

}  // namespace
