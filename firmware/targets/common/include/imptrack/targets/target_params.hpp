// The parameter set compiled into the MCU images and used by the host side of the PIL
// comparison. Exactly one include selects it; the rest of the code only uses
// imptrack::targets::params and kParamsName.
//
// To switch to the design tool's generated header, replace the block below with
//   #include "imptrack/params/hydraulic_1khz.hpp"
//   namespace imptrack::targets { namespace params = imptrack::params::hydraulic_1khz; ... }
#pragma once

#if __has_include("imptrack/params/hydraulic_1khz.hpp") && !defined(IMPTRACK_PIL_TEST_PARAMS)
#include "imptrack/params/hydraulic_1khz.hpp"
namespace imptrack::targets {
namespace params = imptrack::params::hydraulic_1khz;
inline constexpr const char* kParamsName = "hydraulic_1khz";
}  // namespace imptrack::targets
#else
#include "imptrack/targets/pil_test_params.hpp"
namespace imptrack::targets {
namespace params = imptrack::targets::pil_test_params;
inline constexpr const char* kParamsName = "pil_test_params";
}  // namespace imptrack::targets
#endif
