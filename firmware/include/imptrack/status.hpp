// Error codes returned as values by firmware code (no exceptions).
#pragma once

#include <cstdint>

namespace imptrack {

enum class Status : std::uint8_t {
  kOk = 0,
  kNonFiniteCoefficient,  // a Phi, Gamma, c_c or f_2 entry is NaN or infinite
  kNonFiniteLimit,        // u_min or u_max is NaN or infinite
  kInvertedLimits,        // u_min >= u_max, or the limits exclude the null command 0
  kZeroOutputMatrix,      // c_c is all zeros: v = c_c x_c could never be set bumplessly
};

constexpr const char* to_string(Status s) noexcept {
  switch (s) {
    case Status::kOk: return "ok";
    case Status::kNonFiniteCoefficient: return "non-finite coefficient";
    case Status::kNonFiniteLimit: return "non-finite limit";
    case Status::kInvertedLimits: return "inverted limits";
    case Status::kZeroOutputMatrix: return "zero output matrix c_c";
  }
  return "unknown status";
}

}  // namespace imptrack
