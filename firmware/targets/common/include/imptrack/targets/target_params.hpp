// The parameter set compiled into the MCU images and used by the host side of the PIL
// comparison (both include this file, so they always agree). The rest of the code only uses
// imptrack::targets::params and kParamsName.
//
// The design tool's generated header is used as soon as it exists
// (firmware/include/imptrack/params/hydraulic_1khz.hpp); until then, or with
// -DIMPTRACK_PIL_TEST_PARAMS, the stand-in pil_test_params.hpp with the same layout. The PIL
// console line and pil_host params print which one a build used.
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
