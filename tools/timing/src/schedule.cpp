#include "imptrack/timing/schedule.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include <fmt/format.h>

#include "imptrack/timing/candump.hpp"

namespace imptrack::timing {
namespace {

// ceil(x / T) for the interference counts. Figures are sums of bit times and periods in
// microseconds; a quotient within 1e-9 above an integer is that integer (floating-point noise
// of an exact tie, where the instance at the boundary is not yet released).
double releases(double x, double T) { return std::max(0.0, std::ceil(x / T - 1e-9)); }

bool converged(double a, double b) { return std::abs(a - b) <= 1e-9 * std::max(1.0, std::abs(b)); }

std::string id_text(std::uint32_t key) {
  if (key & kCanEffFlag) return fmt::format("0x{:08x}", key & kCanEffMask);
  return fmt::format("0x{:x}", key);
}

}  // namespace

std::uint64_t arbitration_rank(std::uint32_t key) {
  // Bits in transmission order: 11-bit base ID, then SRR/RTR (a standard data frame's dominant
  // RTR beats an extended frame's recessive SRR), IDE, then the 18 extension bits.
  if (key & kCanEffFlag) {
    const std::uint32_t id = key & kCanEffMask;
    return (static_cast<std::uint64_t>(id >> 18) << 19) | (1u << 18) | (id & 0x3FFFFu);
  }
  return static_cast<std::uint64_t>(key & kCanSffMask) << 19;
}

std::vector<RtaResult> response_times(const std::vector<RtaMessage>& set, const RtaConfig& cfg) {
  if (!(cfg.tau_bit_us > 0.0) || !std::isfinite(cfg.tau_bit_us))
    throw std::invalid_argument("bit time must be positive");
  if (cfg.errors.enabled() && cfg.errors.burst == 0)
    throw std::invalid_argument("error burst must be at least 1");
  for (const auto& m : set) {
    const std::string id = id_text(m.key);
    if (!(m.T_us > 0.0) || !std::isfinite(m.T_us))
      throw std::invalid_argument(id + ": period must be positive");
    if (!(m.C_us > 0.0) || !std::isfinite(m.C_us))
      throw std::invalid_argument(id + ": transmission time must be positive");
    if (!(m.J_us >= 0.0) || !std::isfinite(m.J_us))
      throw std::invalid_argument(id + ": jitter must be >= 0");
    if (!(m.D_us >= 0.0) || !std::isfinite(m.D_us))
      throw std::invalid_argument(id + ": deadline must be >= 0");
  }
  std::vector<std::size_t> order(set.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return arbitration_rank(set[a].key) < arbitration_rank(set[b].key);
  });
  for (std::size_t i = 1; i < order.size(); ++i)
    if (arbitration_rank(set[order[i]].key) == arbitration_rank(set[order[i - 1]].key))
      throw std::invalid_argument(id_text(set[order[i]].key) + ": identifier used by two messages");

  const double tau = cfg.tau_bit_us;
  std::vector<RtaResult> out(set.size());
  // Blocking: the longest frame of lower priority (suffix maximum over the priority order).
  std::vector<double> lower_max(order.size() + 1, 0.0);
  for (std::size_t p = order.size(); p-- > 0;)
    lower_max[p] = std::max(lower_max[p + 1], set[order[p]].C_us);

  double hep_max_c = 0.0;
  for (std::size_t p = 0; p < order.size(); ++p) {
    const RtaMessage& m = set[order[p]];
    RtaResult& r = out[order[p]];
    r.D_us = m.D_us > 0.0 ? m.D_us : m.T_us;
    r.B_us = lower_max[p + 1];
    hep_max_c = std::max(hep_max_c, m.C_us);
    const double err_cost = cfg.errors.overhead_bits * tau + hep_max_c;
    auto E = [&](double t) {
      if (!cfg.errors.enabled() || t <= 0.0) return 0.0;
      return (cfg.errors.burst + releases(t, cfg.errors.interval_us) - 1.0) * err_cost;
    };
    // hep(m) = order[0..p]; hp(m) = order[0..p-1].
    double u = cfg.errors.enabled() ? err_cost / cfg.errors.interval_us : 0.0;
    for (std::size_t k = 0; k <= p; ++k) u += set[order[k]].C_us / set[order[k]].T_us;
    if (u >= 1.0 - 1e-12) continue;  // unbounded busy period: R stays infinite

    double t = m.C_us;
    bool ok = true;
    for (;;) {
      double next = r.B_us + E(t);
      for (std::size_t k = 0; k <= p; ++k) {
        const RtaMessage& x = set[order[k]];
        next += releases(t + x.J_us, x.T_us) * x.C_us;
      }
      if (next > cfg.horizon_us) {
        ok = false;
        break;
      }
      if (converged(next, t)) {
        t = std::max(next, t);
        break;
      }
      t = next;
    }
    if (!ok) continue;
    r.busy_period_us = t;
    const double q_count = releases(t + m.J_us, m.T_us);
    if (q_count > static_cast<double>(cfg.max_instances)) continue;
    r.instances = static_cast<std::size_t>(std::max(1.0, q_count));

    double worst = -std::numeric_limits<double>::infinity();
    double w_prev = -m.C_us;
    for (std::size_t q = 0; q < r.instances && ok; ++q) {
      const double qc = static_cast<double>(q) * m.C_us;
      double w = std::max(r.B_us + qc, w_prev + m.C_us);
      for (;;) {
        double next = r.B_us + qc + E(w + m.C_us);
        for (std::size_t k = 0; k < p; ++k) {
          const RtaMessage& x = set[order[k]];
          next += releases(w + x.J_us + tau, x.T_us) * x.C_us;
        }
        if (next > cfg.horizon_us) {
          ok = false;
          break;
        }
        if (converged(next, w)) {
          w = std::max(next, w);
          break;
        }
        w = next;
      }
      if (!ok) break;
      w_prev = w;
      const double rq = m.J_us + w - static_cast<double>(q) * m.T_us + m.C_us;
      if (rq > worst) {
        worst = rq;
        r.worst_instance = q;
      }
    }
    if (!ok) continue;
    r.bounded = true;
    r.R_us = worst;
    r.schedulable = r.R_us <= r.D_us * (1.0 + 1e-12);
  }
  return out;
}

bool all_schedulable(const std::vector<RtaResult>& r) {
  return std::all_of(r.begin(), r.end(), [](const RtaResult& x) { return x.schedulable; });
}

}  // namespace imptrack::timing
