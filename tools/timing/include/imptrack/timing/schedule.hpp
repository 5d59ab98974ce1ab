// Worst-case response-time analysis of a CAN message set (Davis, Burns, Bril, Lukkien, "Controller
// Area Network (CAN) schedulability analysis: refuted, revisited and revised", Real-Time Systems
// 35(3), 2007: the revised analysis of Section 5).
//
// Model: one bus; non-preemptive fixed priorities by identifier (arbitration order: the 11-bit
// base ID, then standard before extended, then the 18 extension bits); each message m is queued
// at most once per period / minimum inter-arrival T_m, up to J_m (queuing jitter) after its
// arrival, and must complete within D_m of its arrival. C_m is its worst-case transmission time
// (worst-case bit stuffing, busload.hpp's worst_frame_bits, 3-bit intermission included).
//
//   B_m   = max { C_k : k of lower priority }                                        (blocking)
//   t_m   = B_m + E_m(t_m) + sum_{k in hep(m)} ceil((t_m + J_k) / T_k) C_k     (level-m busy
//   period) Q_m   = ceil((t_m + J_m) / T_m)                                  (instances in the busy
//   period) w_m(q)= B_m + q C_m + E_m(w_m(q) + C_m) + sum_{k in hp(m)} ceil((w_m(q) + J_k +
//   tau_bit) / T_k) C_k R_m   = max_{q = 0 .. Q_m - 1} ( J_m + w_m(q) - q T_m + C_m )
//
// tau_bit is the nominal (arbitration) bit time. Error model (off unless given): the simple
// sporadic model of Tindell et al. as used by Davis et al.,
//   E_m(t) = (n_burst + ceil(t / T_error) - 1) (31 tau_bit + max_{k in hep(m)} C_k),  t > 0,
// i.e. an error signalling overhead of 31 bit times plus the retransmission of the longest frame
// that can be hit. Fixed points are found by iteration from below; a busy period whose
// utilisation of hep(m) is >= 1 (or longer than `horizon_us`) is unbounded: R = infinity.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace imptrack::timing {

struct RtaMessage {
  std::uint32_t key = 0;  // Frame::key(): ID | kCanEffFlag for 29-bit IDs
  std::string name;
  double C_us = 0.0;  // worst-case transmission time
  double T_us = 0.0;  // period or minimum inter-arrival time, > 0
  double J_us = 0.0;  // queuing jitter, >= 0
  double D_us = 0.0;  // deadline from arrival; 0 = T
};

struct ErrorModel {
  double interval_us = 0.0;  // T_error, minimum time between error bursts; 0 = no errors
  unsigned burst = 1;        // n_burst, errors at the start of the interval
  unsigned overhead_bits = 31;
  [[nodiscard]] bool enabled() const { return interval_us > 0.0; }
};

struct RtaConfig {
  double tau_bit_us = 2.0;  // nominal bit time
  ErrorModel errors;
  double horizon_us = 1e9;             // a busy period longer than this is treated as unbounded
  std::size_t max_instances = 100000;  // more instances in one busy period: unbounded
};

struct RtaResult {
  double B_us = 0.0;
  double busy_period_us = 0.0;
  std::size_t instances = 0;       // Q_m
  std::size_t worst_instance = 0;  // the q that gave R
  double R_us = std::numeric_limits<double>::infinity();
  double D_us = 0.0;
  bool bounded = false;
  bool schedulable = false;
  [[nodiscard]] double slack_us() const { return D_us - R_us; }
};

// Arbitration order: smaller = higher priority.
std::uint64_t arbitration_rank(std::uint32_t key);

// Response times in the order of `set`. Throws std::invalid_argument for T <= 0, negative C or J,
// duplicate identifiers, or a non-finite figure.
std::vector<RtaResult> response_times(const std::vector<RtaMessage>& set, const RtaConfig& cfg);

// True if every result is schedulable.
bool all_schedulable(const std::vector<RtaResult>& r);

}  // namespace imptrack::timing
