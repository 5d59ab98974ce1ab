// Stand-in controller parameters for the MCU images and the PIL comparison, used until the
// design tool's generated header imptrack/params/hydraulic_1khz.hpp is selected in
// target_params.hpp. Same namespace layout as the generated header (kN, kR, kRateHz,
// kDelaySamples, kDouble, kFloat, FixedValue, FixedCoef, kFixedScaling, kFixed, kShort), so
// switching is one include.
//
// Values: a 2 Hz sinusoid internal model (R = 2) sampled at 1 kHz by zero-order hold,
//   Phi = [[cos wT, sin(wT)/w], [-w sin wT, cos wT]], Gamma = k_b [(1 - cos wT)/w^2, sin(wT)/w],
// c_c = [1 0], plant-state feedback f_2 on x = [x_p (m), v_p (m/s), P_L (Pa)], limits +-10 V.
// Plausible magnitudes for the hydraulic actuator, not a certified design: the PIL test checks
// that target and host compute the same bits, not how well the loop tracks.
#pragma once

#include <cstddef>

#include "imptrack/controller.hpp"
#include "imptrack/fixed.hpp"
#include "imptrack/scaling.hpp"

namespace imptrack::targets::pil_test_params {

inline constexpr std::size_t kN = 3;
inline constexpr std::size_t kR = 2;
inline constexpr double kRateHz = 1000.0;
inline constexpr std::size_t kDelaySamples = 0;

inline constexpr ControllerParams<double, double, kN, kR> kDouble{
    {{0.9999210442038161, 0.0009999736812627356}, {-0.15790951432902756, 0.9999210442038161}},
    {0.000999986840596842, 1.9999473625254713},
    {1.0, 0.0},
    {-800.0, -5.0, -1.0e-6},
    -10.0,
    10.0,
};

inline constexpr ControllerParams<float, float, kN, kR> kFloat =
    convert_params<float, float>(kDouble, Scaling<kN, kR>::identity());

using FixedValue = Fixed<24>;
using FixedCoef = Fixed<27>;

// Power-of-two scales (physical = s * scaled): position in 1/128 m, pressure in 2^18 Pa,
// command in 8 V (so that every scaled coefficient is below 1.5, as ShortCoef needs).
inline constexpr Scaling<kN, kR> kFixedScaling{
    {1.0 / 128.0, 1.0, 262144.0},
    1.0 / 128.0,
    8.0,
    {1.0, 8.0},
};

inline constexpr ControllerParams<FixedValue, FixedCoef, kN, kR> kFixed =
    convert_params<FixedValue, FixedCoef>(kDouble, kFixedScaling);

inline constexpr ControllerParams<FixedValue, ShortCoef, kN, kR> kShort =
    convert_params<FixedValue, ShortCoef>(kDouble, kFixedScaling);

}  // namespace imptrack::targets::pil_test_params
