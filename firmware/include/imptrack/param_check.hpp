// The verdict of Controller::create on a parameter set, returned as a value (no exceptions).
// Not to be confused with hal::Status, the result of a bus or clock operation.
#pragma once

#include <cstdint>

namespace imptrack {

enum class ParamCheck : std::uint8_t {
  kOk = 0,
  kNonFiniteCoefficient,  // a Phi, Gamma, c_c or f_2 entry is NaN or infinite
  kNonFiniteLimit,        // u_min or u_max is NaN or infinite
  kInvertedLimits,        // u_min >= u_max, or the limits exclude the null command 0
  kZeroOutputMatrix,      // c_c is all zeros: v = c_c x_c could never be set bumplessly
};

constexpr const char* to_string(ParamCheck s) noexcept {
  switch (s) {
    case ParamCheck::kOk: return "ok";
    case ParamCheck::kNonFiniteCoefficient: return "non-finite coefficient";
    case ParamCheck::kNonFiniteLimit: return "non-finite limit";
    case ParamCheck::kInvertedLimits: return "inverted limits";
    case ParamCheck::kZeroOutputMatrix: return "zero output matrix c_c";
  }
  return "unknown status";
}

}  // namespace imptrack
