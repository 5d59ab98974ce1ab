// A candump log from a real SIL run. The log is given at run time by the environment variable
// IMPTRACK_SIL_CANDUMP_LOG or at configure time by the CMake cache variable of the same name;
// without one the test is skipped (this machine has no CAN support to record one itself).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "imptrack/timing/analyzer.hpp"

#ifndef IMPTRACK_SIL_CANDUMP_LOG
#define IMPTRACK_SIL_CANDUMP_LOG ""
#endif
#ifndef IMPTRACK_TIMING_DBC
#define IMPTRACK_TIMING_DBC ""
#endif

using namespace imptrack::timing;

namespace {
std::string log_path() {
  if (const char* e = std::getenv("IMPTRACK_SIL_CANDUMP_LOG"); e && *e) return e;
  return IMPTRACK_SIL_CANDUMP_LOG;
}
}  // namespace

TEST(SilLog, RealRunIsConsistent) {
  const std::string path = log_path();
  if (path.empty() || !std::filesystem::exists(path))
    GTEST_SKIP()
        << "no SIL candump log: set IMPTRACK_SIL_CANDUMP_LOG=/path/to/candump.log (environment) or "
           "-DIMPTRACK_SIL_CANDUMP_LOG=... (CMake) to check a real run"
        << (path.empty() ? "" : " (given path '" + path + "' does not exist)");
  Dbc dbc;
  AnalyzerConfig cfg;
  const std::string dbc_path = IMPTRACK_TIMING_DBC;
  if (!dbc_path.empty() && std::filesystem::exists(dbc_path)) {
    dbc = load_dbc(dbc_path);
    cfg.dbc = &dbc;
  }
  Analyzer an(cfg);
  std::ifstream in(path);
  ASSERT_TRUE(in) << path;
  std::string line;
  std::uint64_t no = 0;
  while (std::getline(in, line)) an.add_line(line, ++no);
  const auto r = an.report();
  RecordProperty("frames", std::to_string(r["frames"].get<std::uint64_t>()));
  std::printf("%s\n", format_table(r).c_str());

  EXPECT_EQ(r["malformed_lines"], 0) << r["malformed"].dump();
  ASSERT_GT(r["frames"].get<std::uint64_t>(), 100u);
  // REFERENCE 0x071, SENSOR, COMMAND (the JSON keys standard IDs without leading zeros).
  for (const char* id : {"0x71", "0x101", "0x180"})
    ASSERT_TRUE(r["ids"].contains(id)) << "no frames with ID " << id;
  const double sensor_rate = r["ids"]["0x101"]["rate_hz"].get<double>();
  const double command_rate = r["ids"]["0x180"]["rate_hz"].get<double>();
  EXPECT_GT(sensor_rate, 0.0);
  EXPECT_NEAR(command_rate, sensor_rate, 0.02 * sensor_rate)
      << "the firmware answers every sensor frame";
  EXPECT_NEAR(r["ids"]["0x71"]["rate_hz"].get<double>(), sensor_rate, 0.02 * sensor_rate);
  // Every COMMAND pairs with a SENSOR by the echoed counter, with a positive latency. The
  // firmware answers within the cycle, so the latency distribution lies below the period one
  // (in lockstep runs the cycle length is set by the simulation speed, not by a clock).
  const auto& l = r["latency_us"];
  EXPECT_GE(l["count"].get<double>(), 0.99 * r["ids"]["0x180"]["count"].get<double>());
  EXPECT_EQ(r["unpaired_commands"], 0);
  EXPECT_GT(l["min"].get<double>(), 0.0);
  EXPECT_LT(l["p50"].get<double>(), r["ids"]["0x101"]["period_us"]["p50"].get<double>());
  EXPECT_LT(l["p99"].get<double>(), r["ids"]["0x101"]["period_us"]["p99"].get<double>());
  // A healthy SIL run on vcan loses nothing.
  EXPECT_EQ(r["lost"], 0);
  EXPECT_EQ(r["duplicates"], 0);
  EXPECT_EQ(r["out_of_order"], 0);
  EXPECT_LT(r["bus_load"]["total_percent"].get<double>(),
            r["bus_load"]["total_percent_worst_case"].get<double>() + 1e-9);
}
