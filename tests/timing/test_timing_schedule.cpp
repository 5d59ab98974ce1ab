// Worst-case response-time analysis: hand-worked sets, an independent bus simulation of the
// critical instant, DBC attributes, the imptrack protocol's verdicts and highest control rates,
// and the log mode's plant-time view.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "imptrack/timing/analyzer.hpp"
#include "imptrack/timing/dbc_attributes.hpp"
#include "imptrack/timing/log_mode.hpp"
#include "imptrack/timing/schedule.hpp"
#include "imptrack/timing/schedule_report.hpp"

#ifndef IMPTRACK_PROJECT_DBC
#error "IMPTRACK_PROJECT_DBC must name firmware/protocol/imptrack.dbc"
#endif

using namespace imptrack::timing;

namespace {

RtaMessage msg(std::uint32_t id, double C, double T, double J = 0.0, double D = 0.0) {
  RtaMessage m;
  m.key = id;
  m.C_us = C;
  m.T_us = T;
  m.J_us = J;
  m.D_us = D;
  return m;
}

RtaConfig tau(double t) {
  RtaConfig c;
  c.tau_bit_us = t;
  return c;
}

const SetMessage* by_name(const MessageSet& s, const std::string& name) {
  for (const auto& m : s.messages)
    if (m.rta.name == name) return &m;
  return nullptr;
}

}  // namespace

// After the three-message example with which Davis et al. refute the 1994 analysis (parameters
// as reconstructed here, not copied from the paper's table): A, B, C with periods 2.5, 3.5,
// 3.5 ms and 1 ms frames (125 kbit/s, tau_bit 8 us). Every figure worked by hand:
//   A: B = 1000, w = 1000, R = 2000.   B: B = 1000, w = 1000 + 1000 = 2000, R = 3000.
//   C: busy period 1000 -> 3000 -> 4000 -> 6000 -> 7000 (A x3, B x2, C x2): Q = 2.
//      q = 0: w = 2000, R = 3000 (all the first-instance analysis sees);
//      q = 1: w = 1000 + 3 A + 2 B = 6000, R = 6000 - 3500 + 1000 = 3500: the worst case.
TEST(Rta, DavisExampleSecondInstanceIsTheWorstCase) {
  const std::vector<RtaMessage> set = {msg(0x1, 1000, 2500), msg(0x2, 1000, 3500),
                                       msg(0x3, 1000, 3500)};
  const auto r = response_times(set, tau(8.0));
  EXPECT_DOUBLE_EQ(r[0].R_us, 2000.0);
  EXPECT_DOUBLE_EQ(r[0].B_us, 1000.0);
  EXPECT_DOUBLE_EQ(r[1].R_us, 3000.0);
  EXPECT_DOUBLE_EQ(r[1].busy_period_us, 5000.0);
  EXPECT_EQ(r[1].instances, 2u);
  EXPECT_DOUBLE_EQ(r[2].B_us, 0.0);
  EXPECT_DOUBLE_EQ(r[2].busy_period_us, 7000.0);
  EXPECT_EQ(r[2].instances, 2u);
  EXPECT_EQ(r[2].worst_instance, 1u);
  EXPECT_DOUBLE_EQ(r[2].R_us, 3500.0);
  EXPECT_TRUE(r[2].schedulable);  // exactly at its deadline
  EXPECT_DOUBLE_EQ(r[2].slack_us(), 0.0);
  // With D_C = 3.4 ms the first-instance analysis (3.0 ms) would accept C; it misses.
  auto tight = set;
  tight[2].D_us = 3400;
  const auto r2 = response_times(tight, tau(8.0));
  EXPECT_DOUBLE_EQ(r2[2].R_us, 3500.0);
  EXPECT_FALSE(r2[2].schedulable);
  EXPECT_FALSE(all_schedulable(r2));
}

// Queuing jitter (tau_bit 1 us): H C=100 T=1000; M C=200 T=1000 J=750 D=2000; L C=300 T=10000.
//   H: B = max(200, 300) = 300, R = 300 + 100 = 400.
//   M: B = 300, w = 300 + 100 = 400, R = 750 + 400 + 200 = 1350; busy period 200 -> 600 -> 800,
//      Q = ceil((800 + 750) / 1000) = 2; q = 1: w = 600, R = 750 + 600 - 1000 + 200 = 550.
//   L: B = 0, w = 0 -> 100 + 200 = 300 -> ceil(1051/1000) = 2 M -> 100 + 400 = 500 -> 500,
//      R = 500 + 300 = 800 (without M's jitter: 600).
TEST(Rta, HandWorkedJitterSet) {
  std::vector<RtaMessage> set = {msg(0x10, 100, 1000), msg(0x20, 200, 1000, 750, 2000),
                                 msg(0x30, 300, 10000)};
  const auto r = response_times(set, tau(1.0));
  EXPECT_DOUBLE_EQ(r[0].B_us, 300.0);
  EXPECT_DOUBLE_EQ(r[0].R_us, 400.0);
  EXPECT_DOUBLE_EQ(r[1].R_us, 1350.0);
  EXPECT_DOUBLE_EQ(r[1].busy_period_us, 800.0);
  EXPECT_EQ(r[1].instances, 2u);
  EXPECT_EQ(r[1].worst_instance, 0u);
  EXPECT_TRUE(r[1].schedulable);
  EXPECT_DOUBLE_EQ(r[2].R_us, 800.0);
  set[1].J_us = 0.0;
  EXPECT_DOUBLE_EQ(response_times(set, tau(1.0))[2].R_us, 600.0);
}

// Sporadic errors every 10 ms on the Davis example: E(t) = ceil(t / 10000) (31 * 8 + 1000) =
// 1248 per error. A: busy period 1000 -> 3248 -> 4248 (Q = 2); q = 0: w = 1000 + E(w + 1000)
// = 2248, R = 3248 > 2500; q = 1: w = 1000 + 1000 + 1248 = 3248, R = 3248 - 2500 + 1000 = 1748.
TEST(Rta, SporadicErrorTermHandWorked) {
  const std::vector<RtaMessage> set = {msg(0x1, 1000, 2500), msg(0x2, 1000, 3500),
                                       msg(0x3, 1000, 3500)};
  RtaConfig c = tau(8.0);
  c.errors.interval_us = 10000;
  const auto r = response_times(set, c);
  EXPECT_DOUBLE_EQ(r[0].busy_period_us, 4248.0);
  EXPECT_EQ(r[0].instances, 2u);
  EXPECT_DOUBLE_EQ(r[0].R_us, 3248.0);
  EXPECT_FALSE(r[0].schedulable);
  // A burst of 2: E(t) = (2 + ceil(t/10000) - 1) 1248; A's first instance: w = 1000 + 2496.
  c.errors.burst = 2;
  EXPECT_DOUBLE_EQ(response_times(set, c)[0].R_us, 1000.0 + 2496.0 + 1000.0);
}

TEST(Rta, OverloadIsUnboundedAndPriorityFollowsArbitration) {
  const std::vector<RtaMessage> over = {msg(0x1, 600, 1000), msg(0x2, 500, 1000)};
  const auto r = response_times(over, tau(1.0));
  EXPECT_TRUE(r[0].bounded);
  EXPECT_FALSE(r[1].bounded);
  EXPECT_TRUE(std::isinf(r[1].R_us));
  EXPECT_FALSE(r[1].schedulable);
  // Standard 0x100 beats extended with base ID 0x100; extended with a lower base beats both.
  const std::uint32_t ext_same = (0x100u << 18) | 5u | kCanEffFlag,
                      ext_low = (0x0FFu << 18) | kCanEffFlag;
  EXPECT_LT(arbitration_rank(0x100), arbitration_rank(ext_same));
  EXPECT_LT(arbitration_rank(ext_low), arbitration_rank(0x100));
  EXPECT_THROW(response_times({msg(0x1, 10, 100), msg(0x1, 10, 100)}, tau(1.0)),
               std::invalid_argument);
  EXPECT_THROW(response_times({msg(0x1, 10, 0)}, tau(1.0)), std::invalid_argument);
}

// Independent check: a bus simulated bit by bit at the critical instant of each message (the
// longest lower-priority frame just started at 0; every higher-priority message and m queued at
// 0 after its full jitter, then at n T - J; arbitration among the frames queued by the time the
// bus goes idle). With every figure a multiple of tau_bit, the analysis must give exactly the
// largest simulated response time over the level-m busy period.
TEST(Rta, MatchesASimulatedCriticalInstantOnRandomSets) {
  std::mt19937_64 rng(20070130);
  int sets = 0, compared = 0, with_jitter = 0, multi_instance = 0;
  while (sets < 1500) {
    std::uniform_int_distribution<int> n_dist(2, 7), c_dist(5, 60), t_dist(60, 900);
    const int n = n_dist(rng);
    std::vector<RtaMessage> set;
    double u = 0;
    const bool jitter = sets % 2 == 1;
    for (int i = 0; i < n; ++i) {
      const double C = c_dist(rng), T = t_dist(rng);
      const double J =
          jitter ? std::uniform_int_distribution<int>(0, static_cast<int>(T) / 2)(rng) : 0.0;
      set.push_back(msg(static_cast<std::uint32_t>(0x10 + i), C, T, J, 1e9));
      u += C / T;
    }
    if (u > 0.97) continue;
    ++sets;
    with_jitter += jitter;
    const auto r = response_times(set, tau(1.0));
    for (int m = 0; m < n; ++m) {
      if (!r[m].bounded) continue;
      double blocking = 0;
      for (int k = m + 1; k < n; ++k) blocking = std::max(blocking, set[k].C_us);
      // Pending instances of hep(m): next queue time per message.
      std::vector<long> next_q(m + 1), sent(m + 1, 0);
      for (int k = 0; k <= m; ++k) next_q[k] = 0;
      auto queue_time = [&](int k, long inst) {
        return inst == 0 ? 0L : static_cast<long>(inst * set[k].T_us - set[k].J_us);
      };
      long t = static_cast<long>(blocking);
      double worst = 0;
      long m_done = 0;
      for (;;) {
        int pick = -1;
        for (int k = 0; k <= m; ++k)
          if (queue_time(k, sent[k]) <= t) {
            pick = k;
            break;
          }
        if (pick < 0) {
          // Idle: the level-m busy period is over once m has no pending instance either.
          break;
        }
        t += static_cast<long>(set[pick].C_us);
        if (pick == m) {
          const double arrival = static_cast<double>(m_done) * set[m].T_us - set[m].J_us;
          worst = std::max(worst, static_cast<double>(t) - arrival);
          ++m_done;
        }
        ++sent[pick];
      }
      ASSERT_GE(m_done, 1);
      if (m_done > 1) ++multi_instance;
      ++compared;
      ASSERT_DOUBLE_EQ(r[m].R_us, worst) << "set " << sets << " message " << m;
    }
  }
  EXPECT_GT(compared, 5000);
  EXPECT_GT(with_jitter, 700);
  EXPECT_GT(multi_instance, 200);  // the later instances of the busy period are exercised
}

TEST(DbcAttributes, DefinitionsDefaultsEnumsAndErrors) {
  const char* text = R"(BO_ 256 A: 8 X
CM_ "a comment; with a semicolon and
two lines";
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 1000;
BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","J1939PG","reserved","reserved","reserved",
  "reserved","reserved","reserved","reserved","reserved","reserved","reserved","StandardCAN_FD","ExtendedCAN_FD";
BA_DEF_ BO_ "Kind" ENUM "No","Yes";
BA_DEF_ "BusType" STRING ;
BA_DEF_DEF_ "GenMsgCycleTime" 50;
BA_DEF_DEF_ "VFrameFormat" "StandardCAN";
BA_ "BusType" "CAN FD";
BA_ "GenMsgCycleTime" BO_ 256 10;
BA_ "VFrameFormat" BO_ 256 14;
BA_ "Kind" BO_ 256 "Yes";
BA_ "GenMsgCycleTime" BO_ 257 5000;
BA_ "Kind" BO_ 258 7;
BA_ "Undefined" BO_ 256 3;
BA_ "GenMsgCycleTime" BO_ 259 2.5;
)";
  const DbcAttributes a = parse_dbc_attributes(text);
  ASSERT_EQ(a.defs.count("VFrameFormat"), 1u);
  EXPECT_EQ(a.defs.at("VFrameFormat").enum_values.size(), 16u);
  EXPECT_EQ(a.message_value("GenMsgCycleTime", 256)->number, 10.0);
  EXPECT_EQ(a.message_value("GenMsgCycleTime", 300)->number, 50.0);  // the default
  EXPECT_FALSE(a.message_assigned("GenMsgCycleTime", 300));
  EXPECT_EQ(a.message_value("VFrameFormat", 256)->text, "StandardCAN_FD");
  EXPECT_EQ(a.message_value("VFrameFormat", 999)->text, "StandardCAN");
  EXPECT_EQ(a.message_value("Kind", 256)->number, 1.0);
  EXPECT_EQ(a.message_value("Undefined", 256)->number, 3.0);  // kept, and reported
  // 5000 out of range, enum index 7 out of range, 2.5 not an integer, Undefined: four errors.
  ASSERT_EQ(a.errors.size(), 4u);
  EXPECT_NE(a.errors[0].reason.find("outside its range"), std::string::npos);
  EXPECT_EQ(a.errors[0].line, 15u);
  EXPECT_EQ(a.message_value("GenMsgCycleTime", 257)->number, 50.0);  // rejected: default
  EXPECT_NE(a.errors[1].reason.find("ENUM index"), std::string::npos);
  EXPECT_NE(a.errors[2].reason.find("Undefined"), std::string::npos);
  EXPECT_NE(a.errors[3].reason.find("non-integer"), std::string::npos);
}

namespace {
MessageSet imptrack_set(double bitrate, double data_bitrate = 0, ScheduleOptions opt = {}) {
  static const Dbc dbc = load_dbc(IMPTRACK_PROJECT_DBC);
  static const DbcAttributes attrs = load_dbc_attributes(IMPTRACK_PROJECT_DBC);
  opt.bus.bitrate = bitrate;
  opt.bus.data_bitrate = data_bitrate;
  return build_message_set(dbc, attrs, opt, nullptr);
}
double max_rate(double bitrate, double data_bitrate, FrameFormat f) {
  const MessageSet s = imptrack_set(bitrate, data_bitrate);
  RtaConfig c = tau(1e6 / bitrate);
  const auto r = max_control_rate(s, BusConfig{bitrate, data_bitrate}, c, f);
  return r.hz.value_or(0.0);
}
}  // namespace

// The imptrack protocol: REFERENCE, SENSOR, COMMAND once per control cycle (1 ms), STATUS every
// 100 ms, SYNC without a period (bus-paced runs only). Worst-case classic frame: 135 bits.
// At 500 kbit/s C = 270 us; COMMAND waits for STATUS (blocking), REFERENCE and SENSOR:
// R = 4 x 270 = 1080 us > 1 ms, so 1 kHz is not schedulable; the highest rate is 1e6/1080 Hz.
TEST(ImptrackProtocol, VerdictsAndHighestControlRates) {
  const MessageSet s500 = imptrack_set(500e3);
  ASSERT_EQ(s500.messages.size(), 4u);
  ASSERT_EQ(s500.excluded.size(), 1u);
  EXPECT_EQ(s500.excluded[0].name, "SYNC");
  ASSERT_TRUE(s500.control_period_us);
  EXPECT_DOUBLE_EQ(*s500.control_period_us, 1000.0);
  const SetMessage* cmd = by_name(s500, "COMMAND");
  const SetMessage* status = by_name(s500, "STATUS");
  ASSERT_TRUE(cmd && status);
  EXPECT_TRUE(cmd->control);
  EXPECT_FALSE(status->control);
  EXPECT_DOUBLE_EQ(status->rta.T_us, 100000.0);
  EXPECT_DOUBLE_EQ(cmd->rta.C_us, 270.0);
  EXPECT_DOUBLE_EQ(cmd->C_best_us, 222.0);  // 111 bits without a stuff bit
  auto verdict = [](const MessageSet& s, double bitrate) {
    std::vector<RtaMessage> v;
    for (const auto& m : s.messages) v.push_back(m.rta);
    return response_times(v, tau(1e6 / bitrate));
  };
  const auto r500 = verdict(s500, 500e3);
  EXPECT_FALSE(all_schedulable(r500));
  for (std::size_t i = 0; i < s500.messages.size(); ++i)
    if (s500.messages[i].rta.name == "COMMAND") {
      EXPECT_DOUBLE_EQ(r500[i].R_us, 1080.0);
    }
  EXPECT_FALSE(all_schedulable(verdict(imptrack_set(125e3), 125e3)));
  EXPECT_TRUE(all_schedulable(verdict(imptrack_set(1e6), 1e6)));

  EXPECT_NEAR(max_rate(125e3, 0, FrameFormat::classic), 1e6 / 4320.0, 1e-3);
  EXPECT_NEAR(max_rate(500e3, 0, FrameFormat::classic), 1e6 / 1080.0, 1e-3);
  EXPECT_NEAR(max_rate(1e6, 0, FrameFormat::classic), 1e6 / 540.0, 1e-3);
  // FD, 8 bytes, BRS at 2 Mbit/s: 32 bits at the nominal rate + 115 at the data rate.
  EXPECT_NEAR(max_rate(500e3, 2e6, FrameFormat::fd), 1e6 / (4 * (32 / 0.5 + 115 / 2.0)), 1e-3);
  // Without BRS an FD frame (147 bits) is longer than a classic one (135).
  EXPECT_LT(max_rate(500e3, 0, FrameFormat::fd), max_rate(500e3, 0, FrameFormat::classic));
}

TEST(ImptrackProtocol, HighestControlRateIsMonotoneInTheBitRate) {
  double prev_c = 0, prev_fd = 0;
  for (double br : {20e3, 50e3, 125e3, 250e3, 500e3, 800e3, 1e6}) {
    const double c = max_rate(br, 0, FrameFormat::classic);
    const double fd = max_rate(br, std::max(br, 2e6), FrameFormat::fd);
    EXPECT_GT(c, prev_c) << br;
    EXPECT_GT(fd, prev_fd) << br;
    prev_c = c;
    prev_fd = fd;
  }
  // A faster data phase helps FD at a fixed nominal rate.
  EXPECT_GT(max_rate(500e3, 5e6, FrameFormat::fd), max_rate(500e3, 2e6, FrameFormat::fd));
}

TEST(ImptrackProtocol, SyncGivenAMinimumInterArrivalScalesWithTheControlRate) {
  static const Dbc dbc = load_dbc(IMPTRACK_PROJECT_DBC);
  const Message* sync = dbc.find_by_name("SYNC");
  ASSERT_NE(sync, nullptr);
  ScheduleOptions opt;
  opt.min_interarrival_us[sync->key()] = 1000;
  const MessageSet s = imptrack_set(1e6, 0, opt);
  EXPECT_TRUE(s.excluded.empty());
  ASSERT_NE(by_name(s, "SYNC"), nullptr);
  EXPECT_TRUE(by_name(s, "SYNC")->control);
  // Four control frames of 135 us at 1 Mbit/s; the lowest of them waits for STATUS and three.
  const auto r = max_control_rate(s, BusConfig{1e6, 0}, tau(1.0), FrameFormat::as_set);
  ASSERT_TRUE(r.hz);
  EXPECT_NEAR(*r.hz, 1e6 / (5 * 135.0), 1e-3);
}

TEST(ScheduleInput, BadInputNamesTheOptionOrField) {
  const Dbc dbc = parse_dbc("BO_ 256 A: 8 X\nBO_ 257 B: 8 X\n");
  const DbcAttributes none;
  ScheduleOptions opt;
  try {
    build_message_set(dbc, none, opt, nullptr);
    FAIL() << "a DBC without periods was accepted";
  } catch (const ScheduleInputError& e) {
    EXPECT_NE(std::string(e.what()).find("no message has a period (A, B)"), std::string::npos)
        << e.what();
  }
  opt.min_interarrival_us[0x100] = 500;
  const MessageSet s = build_message_set(dbc, none, opt, nullptr);
  ASSERT_EQ(s.messages.size(), 1u);
  EXPECT_EQ(s.messages[0].period_source, "--min-interarrival");
  ASSERT_EQ(s.excluded.size(), 1u);
  EXPECT_NE(s.excluded[0].reason.find("--min-interarrival 0x101=US"), std::string::npos);
  opt.min_interarrival_us[0x100] = -5;
  EXPECT_THROW(build_message_set(dbc, none, opt, nullptr), ScheduleInputError);
  opt.min_interarrival_us = {{0x300, 10}};
  EXPECT_THROW(build_message_set(dbc, none, opt, nullptr), ScheduleInputError);
  EXPECT_THROW(parse_id_value("0x100", "--min-interarrival"), ScheduleInputError);
  EXPECT_THROW(parse_id_value("0x100=abc", "--min-interarrival"), ScheduleInputError);
  EXPECT_THROW(parse_id_value("zz=5", "--jitter"), ScheduleInputError);
  EXPECT_EQ(parse_id_value("0x101=250.5", "--jitter").second, 250.5);
  EXPECT_THROW(parse_error_model("sporadic=0"), ScheduleInputError);
  EXPECT_THROW(parse_error_model("burst=2"), ScheduleInputError);
  EXPECT_THROW(parse_error_model("sporadic=100,often=1"), ScheduleInputError);
  EXPECT_EQ(parse_error_model("sporadic=1000,burst=3").burst, 3u);
  // More than 8 bytes without an FD frame format.
  const Dbc big = parse_dbc("BO_ 256 BIG: 12 X\n");
  const DbcAttributes cyc = parse_dbc_attributes(
      "BA_DEF_ BO_ \"GenMsgCycleTime\" INT 0 100;\nBA_ \"GenMsgCycleTime\" BO_ 256 10;\n");
  EXPECT_THROW(build_message_set(big, cyc, ScheduleOptions{}, nullptr), ScheduleInputError);
}

// The goal (a 20-message set analysed in under 10 ms) is measured here and printed, not asserted
// as a time; the assertions check the analysis ran over the whole set.
TEST(Rta, TwentyMessageSetAnalysisTimeIsMeasured) {
  std::vector<RtaMessage> set;
  for (int i = 0; i < 20; ++i)
    set.push_back(msg(static_cast<std::uint32_t>(0x100 + i), 270, 1000.0 * (5 + 2 * i)));
  const auto t0 = std::chrono::steady_clock::now();
  constexpr int kRuns = 200;
  std::size_t bounded = 0;
  for (int k = 0; k < kRuns; ++k)
    for (const auto& r : response_times(set, tau(2.0))) bounded += r.bounded;
  const double us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() /
      kRuns;
  std::printf("20-message set: %.1f us per analysis (goal < 10 ms)\n", us);
  EXPECT_EQ(bounded, 20u * kRuns);
}

// Lockstep: the wall-clock SENSOR period is far from the 1 ms control period; the plant-time
// view counts steps by the SENSOR frames and their counter.
TEST(LogMode, DetectsLockstepAndGivesThePlantTimeView) {
  AnalyzerConfig cfg;
  Analyzer an(cfg);
  std::int64_t t = 1'797'104'919'000'000'000;
  for (int k = 0; k < 400; ++k) {
    Frame s, c;
    s.id = 0x101;
    s.len = c.len = 8;
    s.data[1] = static_cast<std::uint8_t>(k & 0xF);
    s.timestamp_ns = t;
    c.id = 0x180;
    c.data[1] = static_cast<std::uint8_t>((k & 0xF) | ((k & 0xF) << 4));
    c.timestamp_ns = t + 300'000 + (k % 7) * 50'000;
    if (k != 200) an.add_frame(s, 0);  // one lost SENSOR
    an.add_frame(c, 0);
    t += 1'445'000 + (k % 5) * 200'000;  // the simulation's speed
  }
  const auto rep = an.report();
  ModeHints h;
  h.control_period_us = 1000.0;
  h.control_period_source = "test";
  const auto m = log_mode(rep, h);
  EXPECT_EQ(m["mode"], "lockstep");
  EXPECT_EQ(m["source"], "detected");
  EXPECT_FALSE(wall_clock_is_loop_time(m));
  const auto& pt = m["plant_time"];
  EXPECT_EQ(pt["steps"].get<std::uint64_t>(), 400u);
  EXPECT_EQ(pt["lost_steps"].get<std::uint64_t>(), 1u);
  EXPECT_DOUBLE_EQ(pt["plant_duration_s"].get<double>(), 0.4);
  EXPECT_DOUBLE_EQ(pt["per_id"]["0x180"]["frames_per_step"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(pt["per_id"]["0x180"]["rate_hz_plant_time"].get<double>(), 1000.0);
  EXPECT_NE(format_log_mode(m).find("simulation's speed"), std::string::npos);
  // Told realtime: no plant-time view, the wall clock is the loop's time.
  h.given = LogMode::realtime;
  const auto r = log_mode(rep, h);
  EXPECT_EQ(r["mode"], "realtime");
  EXPECT_TRUE(r["plant_time"].is_null());
  EXPECT_THROW(parse_log_mode("fast"), std::invalid_argument);
}

// Bus-paced: one SYNC per plant step; steps are counted by SYNC frames.
TEST(LogMode, DetectsBusPacedFromSyncFrames) {
  AnalyzerConfig cfg;
  Analyzer an(cfg);
  std::int64_t t = 1'797'104'919'000'000'000;
  for (int k = 0; k < 50; ++k) {
    for (std::uint32_t id : {0x101u, 0x080u, 0x180u}) {
      Frame f;
      f.id = id;
      f.len = 8;
      f.data[1] = static_cast<std::uint8_t>((k & 0xF) | (id == 0x180u ? (k & 0xF) << 4 : 0));
      f.timestamp_ns = t;
      if (!(id == 0x080u && k == 20)) an.add_frame(f, 0);  // one SYNC lost
      t += 200'000;
    }
    t += 3'000'000;
  }
  ModeHints h;
  h.sync_key = 0x080;
  h.control_period_us = 1000.0;
  const auto m = log_mode(an.report(), h);
  EXPECT_EQ(m["mode"], "bus-paced");
  EXPECT_EQ(m["plant_time"]["step_frame"], "0x80");
  EXPECT_EQ(m["plant_time"]["steps"].get<std::uint64_t>(), 50u);
  EXPECT_EQ(m["plant_time"]["lost_steps"].get<std::uint64_t>(), 1u);
}
