// The axis's supervisor: its transition table, walked row by row against the table documented in
// supervisor.hpp, and the runs, the enable edge and the lost time base that feed it.
#include "imptrack/app/supervisor.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

namespace imptrack::app {
namespace {

using State = Supervisor::State;
using Action = Supervisor::Action;
using Guards = Supervisor::Guards;
using protocol::ControllerState;

// The documented table as data: a row matches when every guard in `need` is true and every
// guard in `veto` is false; the first matching row of the state wins, no row means stay.
enum G : unsigned {
  kImplausible = 1u << 0,
  kTimedOut = 1u << 1,
  kStop = 1u << 2,
  kUsable = 1u << 3,
  kReady = 1u << 4,
  kResetEdge = 1u << 5,
  kSensorValid = 1u << 6,
  kAllGuards = (1u << 7) - 1u,
};
enum class FaultRule { kSet, kKeep };
struct Row {
  State from;
  unsigned need, veto;
  State to;
  Action action;
  FaultRule rule;
  FaultCode code;  // with kSet
};
const std::vector<Row> kTable = {
    {State::kRunning, kImplausible, 0, State::kFault, Action::kSafeState, FaultRule::kSet,
     FaultCode::kSensorImplausible},
    {State::kRunning, kTimedOut | kSensorValid, 0, State::kFault, Action::kSafeState,
     FaultRule::kSet, FaultCode::kReferenceTimeout},
    {State::kRunning, kTimedOut, kSensorValid, State::kFault, Action::kSafeState, FaultRule::kSet,
     FaultCode::kSensorTimeout},
    {State::kRunning, kStop, 0, State::kStopped, Action::kStop, FaultRule::kSet, FaultCode::kNone},
    {State::kStartUp, kReady, 0, State::kRunning, Action::kStart, FaultRule::kSet,
     FaultCode::kNone},
    {State::kStopped, kReady, 0, State::kRunning, Action::kStart, FaultRule::kSet,
     FaultCode::kNone},
    {State::kFault, kReady | kResetEdge, 0, State::kRunning, Action::kRecover, FaultRule::kSet,
     FaultCode::kNone},
    {State::kFault, kResetEdge | kUsable, 0, State::kResetArmed, Action::kNone, FaultRule::kKeep,
     FaultCode::kNone},
    {State::kResetArmed, 0, kUsable, State::kFault, Action::kNone, FaultRule::kKeep,
     FaultCode::kNone},
    {State::kResetArmed, kReady, 0, State::kRunning, Action::kRecover, FaultRule::kSet,
     FaultCode::kNone},
};

Guards guards(unsigned bits) {
  Guards g;
  g.implausible = bits & kImplausible;
  g.timed_out = bits & kTimedOut;
  g.stop = bits & kStop;
  g.usable = bits & kUsable;
  g.ready = bits & kReady;
  g.reset_edge = bits & kResetEdge;
  g.sensor_valid = bits & kSensorValid;
  return g;
}

TEST(Supervisor, TransitionTableMatchesTheDocumentedOneForEveryStateAndGuard) {
  const State states[] = {State::kStartUp, State::kRunning, State::kStopped, State::kFault,
                          State::kResetArmed};
  const FaultCode held[] = {FaultCode::kNone, FaultCode::kSensorTimeout,
                            FaultCode::kReferenceTimeout, FaultCode::kSensorImplausible};
  std::vector<int> hits(kTable.size(), 0);
  for (const State s : states) {
    for (const FaultCode f : held) {
      for (unsigned bits = 0; bits <= kAllGuards; ++bits) {
        State to = s;
        Action action = Action::kNone;
        FaultCode code = f;
        for (std::size_t i = 0; i < kTable.size(); ++i) {
          const Row& r = kTable[i];
          if (r.from != s || (bits & r.need) != r.need || (bits & r.veto) != 0) continue;
          to = r.to;
          action = r.action;
          code = r.rule == FaultRule::kSet ? r.code : f;
          ++hits[i];
          break;
        }
        const auto t = Supervisor::transition(s, f, guards(bits));
        ASSERT_EQ(t.next, to) << to_string(s) << " guards 0x" << std::hex << bits;
        ASSERT_EQ(t.action, action) << to_string(s) << " guards 0x" << std::hex << bits;
        ASSERT_EQ(t.fault, code) << to_string(s) << " guards 0x" << std::hex << bits;
      }
    }
  }
  for (std::size_t i = 0; i < kTable.size(); ++i) EXPECT_GT(hits[i], 0) << "row " << i;
}

// A supervisor driven cycle by cycle with the stages' events.
struct Drive {
  SupervisorConfig cfg;
  Supervisor sup;
  explicit Drive(SupervisorConfig c = {}) : cfg(c), sup(c) {}
  Action cycle(bool usable, bool enable = true, bool implausible = false, bool sensor_valid = true,
               bool has_reference = true) {
    Supervisor::Inputs in;
    in.implausible = implausible;
    in.usable = usable;
    in.sensor_valid = sensor_valid;
    in.has_reference = has_reference;
    in.enable_request = enable;
    return sup.update(in);
  }
  void start() {
    for (int i = 0; i < cfg.valid_cycles_to_recover - 1; ++i) ASSERT_EQ(cycle(true), Action::kNone);
    ASSERT_EQ(cycle(true), Action::kStart);
    ASSERT_EQ(sup.state(), State::kRunning);
  }
  void fault_by_timeout() {
    for (int i = 0; i < cfg.invalid_cycles_to_safe; ++i) (void)cycle(false, true, false, false);
    ASSERT_EQ(sup.state(), State::kFault);
  }
};

TEST(Supervisor, FirstStartNeedsMUsableCyclesWithEnableButNoEdge) {
  Drive d;
  EXPECT_EQ(d.sup.state(), State::kStartUp);
  EXPECT_EQ(d.sup.controller_state(), ControllerState::kSafeState);
  // Without a REFERENCE there is no EnableRequest: no start however long the data is usable.
  for (int i = 0; i < 100; ++i) ASSERT_EQ(d.cycle(true, true, false, true, false), Action::kNone);
  // EnableRequest low: no start either.
  for (int i = 0; i < 100; ++i) ASSERT_EQ(d.cycle(true, false), Action::kNone);
  // One unusable cycle restarts the run; then M usable cycles with EnableRequest set start the
  // axis, with no edge needed (there is no fault to reset).
  EXPECT_EQ(d.cycle(false), Action::kNone);
  d.start();
  EXPECT_TRUE(d.sup.running());
  EXPECT_EQ(d.sup.controller_state(), ControllerState::kRunning);
  EXPECT_EQ(d.sup.fault(), FaultCode::kNone);
}

TEST(Supervisor, TimeoutAfterNUnusableCyclesNamesTheInvalidStream) {
  Drive d;
  d.start();
  EXPECT_EQ(d.cycle(false), Action::kNone);  // tolerated gaps
  EXPECT_EQ(d.cycle(false), Action::kNone);
  EXPECT_EQ(d.cycle(false, true, false, true), Action::kSafeState);  // N = 3, SENSOR VALID
  EXPECT_EQ(d.sup.fault(), FaultCode::kReferenceTimeout);
  EXPECT_EQ(d.sup.controller_state(), ControllerState::kFault);
  Drive e;
  e.start();
  for (int i = 0; i < 2; ++i) (void)e.cycle(false);
  EXPECT_EQ(e.cycle(false, true, false, false), Action::kSafeState);
  EXPECT_EQ(e.sup.fault(), FaultCode::kSensorTimeout);
  // A usable cycle in between restarts the count.
  Drive f;
  f.start();
  for (int i = 0; i < 50; ++i) {
    ASSERT_EQ(f.cycle(false), Action::kNone);
    ASSERT_EQ(f.cycle(false), Action::kNone);
    ASSERT_EQ(f.cycle(true), Action::kNone);
  }
  EXPECT_TRUE(f.sup.running());
}

TEST(Supervisor, ImplausibleSampleIsAFaultAtOnceAndWinsOverTimeout) {
  Drive d;
  d.start();
  (void)d.cycle(false);
  (void)d.cycle(false);
  EXPECT_EQ(d.cycle(false, true, true, false), Action::kSafeState);  // both hold: implausible
  EXPECT_EQ(d.sup.fault(), FaultCode::kSensorImplausible);
  // Outside kRunning an implausible sample changes nothing by itself (it is not usable).
  EXPECT_EQ(d.cycle(false, true, true), Action::kNone);
  EXPECT_EQ(d.sup.fault(), FaultCode::kSensorImplausible);
}

TEST(Supervisor, WithdrawnEnableIsAControlledStopAndRestartsWithoutFaultReset) {
  Drive d;
  d.start();
  EXPECT_EQ(d.cycle(true, false), Action::kStop);
  EXPECT_EQ(d.sup.state(), State::kStopped);
  EXPECT_EQ(d.sup.fault(), FaultCode::kNone);
  EXPECT_EQ(d.sup.controller_state(), ControllerState::kSafeState);
  // The usable run went on during the stop: the enable alone restarts.
  EXPECT_EQ(d.cycle(true, true), Action::kStart);
  // A REFERENCE-less stream does not stop the axis (no EnableRequest in force to withdraw).
  EXPECT_EQ(d.cycle(true, false, false, true, false), Action::kNone);
  EXPECT_TRUE(d.sup.running());
}

TEST(Supervisor, FaultResetIsARisingEdgeWhileTheDataIsUsable) {
  Drive d;
  d.start();
  d.fault_by_timeout();
  // Enable held high: no edge, no restart.
  for (int i = 0; i < 60; ++i) ASSERT_EQ(d.cycle(true), Action::kNone);
  EXPECT_EQ(d.sup.state(), State::kFault);
  // Edge after M usable cycles: recovery at once.
  EXPECT_EQ(d.cycle(true, false), Action::kNone);
  EXPECT_EQ(d.cycle(true, true), Action::kRecover);
  EXPECT_EQ(d.sup.fault(), FaultCode::kNone);
  EXPECT_TRUE(d.sup.running());
}

TEST(Supervisor, EdgeOnUnusableDataIsIgnoredEdgeOnUsableDataIsArmed) {
  Drive d;
  d.start();
  d.fault_by_timeout();
  (void)d.cycle(false, false);
  EXPECT_EQ(d.cycle(false, true), Action::kNone);  // the edge, data not usable: ignored
  EXPECT_EQ(d.sup.state(), State::kFault);
  for (int i = 0; i < 60; ++i) ASSERT_EQ(d.cycle(true), Action::kNone);
  EXPECT_EQ(d.sup.state(), State::kFault);

  Drive e;
  e.start();
  e.fault_by_timeout();
  (void)e.cycle(true, false);
  EXPECT_EQ(e.cycle(true, true), Action::kNone);  // the edge after 2 usable cycles: armed
  EXPECT_EQ(e.sup.state(), State::kResetArmed);
  EXPECT_EQ(e.sup.controller_state(), ControllerState::kFault);
  EXPECT_EQ(e.sup.fault(), FaultCode::kSensorTimeout);  // still reported until the restart
  // Armed, the restart comes with the M-th usable cycle, also if the enable dropped meanwhile
  // and came back (that is a second edge).
  int cycles = 2;
  Action a = Action::kNone;
  while (a == Action::kNone && cycles < 100) {
    a = e.cycle(true, cycles != 10);
    ++cycles;
  }
  EXPECT_EQ(a, Action::kRecover);
  EXPECT_EQ(cycles, e.cfg.valid_cycles_to_recover);
}

TEST(Supervisor, AnArmedResetIsForgottenWhenTheDataFails) {
  Drive d;
  d.start();
  d.fault_by_timeout();
  (void)d.cycle(true, false);
  (void)d.cycle(true, true);
  ASSERT_EQ(d.sup.state(), State::kResetArmed);
  EXPECT_EQ(d.cycle(false), Action::kNone);
  EXPECT_EQ(d.sup.state(), State::kFault);
  for (int i = 0; i < 60; ++i) ASSERT_EQ(d.cycle(true), Action::kNone);
  EXPECT_EQ(d.sup.state(), State::kFault);
}

TEST(Supervisor, LostTimeBaseIsASensorTimeoutAndRestartsTheRuns) {
  Drive d;
  d.start();
  EXPECT_EQ(d.sup.time_base_lost(), Action::kSafeState);
  EXPECT_EQ(d.sup.state(), State::kFault);
  EXPECT_EQ(d.sup.fault(), FaultCode::kSensorTimeout);
  // Not running: no second safe-state entry; an armed reset is forgotten.
  (void)d.cycle(true, false);
  (void)d.cycle(true, true);
  ASSERT_EQ(d.sup.state(), State::kResetArmed);
  EXPECT_EQ(d.sup.time_base_lost(), Action::kNone);
  EXPECT_EQ(d.sup.state(), State::kFault);
  // The valid run restarted: a reset needs M usable cycles again.
  (void)d.cycle(true, false);
  int cycles = 0;
  Action a = Action::kNone;
  while (a == Action::kNone && cycles < 100) {
    a = d.cycle(true, true);
    ++cycles;
  }
  EXPECT_EQ(a, Action::kRecover);
  EXPECT_EQ(cycles, d.cfg.valid_cycles_to_recover - 1);
  // In start-up it changes only the runs.
  Drive e;
  EXPECT_EQ(e.sup.time_base_lost(), Action::kNone);
  EXPECT_EQ(e.sup.state(), State::kStartUp);
  EXPECT_EQ(e.sup.fault(), FaultCode::kNone);
}

TEST(Supervisor, RunsSaturateInsteadOfWrapping) {
  // 65,540 usable cycles without enable: a 16-bit valid run that wrapped would stand at 4, and
  // the enable would not start the axis for another 16 cycles.
  Drive d;
  for (int i = 0; i < 65540; ++i) ASSERT_EQ(d.cycle(true, false), Action::kNone);
  EXPECT_EQ(d.cycle(true, true), Action::kStart);
  // The largest N: 254 unusable cycles are tolerated, the 255th is the timeout.
  SupervisorConfig cfg;
  cfg.invalid_cycles_to_safe = 255;
  Drive e{cfg};
  e.start();
  for (int i = 0; i < 254; ++i) ASSERT_EQ(e.cycle(false), Action::kNone) << i;
  EXPECT_EQ(e.cycle(false), Action::kSafeState);
  for (int i = 0; i < 300; ++i) ASSERT_EQ(e.cycle(false), Action::kNone);
  EXPECT_EQ(e.sup.state(), State::kFault);
}

TEST(Supervisor, ConfiguredNAndM) {
  SupervisorConfig cfg;
  cfg.invalid_cycles_to_safe = 1;
  cfg.valid_cycles_to_recover = 1;
  Drive d{cfg};
  EXPECT_EQ(d.cycle(true), Action::kStart);       // M = 1
  EXPECT_EQ(d.cycle(false), Action::kSafeState);  // N = 1
  EXPECT_EQ(d.cycle(true, false), Action::kNone);
  EXPECT_EQ(d.cycle(true, true), Action::kRecover);
}

TEST(Supervisor, StatesHaveNames) {
  EXPECT_STREQ(to_string(State::kStartUp), "START_UP");
  EXPECT_STREQ(to_string(State::kRunning), "RUNNING");
  EXPECT_STREQ(to_string(State::kStopped), "STOPPED");
  EXPECT_STREQ(to_string(State::kFault), "FAULT");
  EXPECT_STREQ(to_string(State::kResetArmed), "RESET_ARMED");
}

}  // namespace
}  // namespace imptrack::app
