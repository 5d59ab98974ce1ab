// The consumer's firmware: the axis application (E2E-checked frames, supervision, the float
// controller with the generated 1 kHz parameters) driven by a REFERENCE and a SENSOR frame per
// cycle. Linked without start-up files or a board: the link shows what the core pulls in
// (tests/install checks that it is no heap, no exceptions, no stdio).
#include <cstddef>
#include <cstdint>

#include "imptrack/app/axis.hpp"
#include "imptrack/controller.hpp"
#include "imptrack/hal/can.hpp"
#include "imptrack/params/hydraulic_1khz.hpp"
#include "imptrack/protocol/messages.hpp"

namespace {

namespace ih = imptrack;
namespace P = imptrack::params::hydraulic_1khz;
using Axis = ih::app::Axis<float, float>;
using Ctl = Axis::Ctrl;

constexpr Ctl make_controller() {
  Ctl c;
  if (Ctl::create(P::kFloat, c) != ih::ParamCheck::kOk) return Ctl{};
  return c;
}
constexpr bool params_ok() {
  Ctl c;
  return Ctl::create(P::kFloat, c) == ih::ParamCheck::kOk;
}
static_assert(params_ok(), "generated parameters rejected by Controller::create");

constexpr auto kScaling = ih::Scaling<Axis::kN, Axis::kR>::identity();
constinit Axis g_axis{make_controller(), Axis::make_gains(kScaling), kScaling};

}  // namespace

// Written by the cycle so the compiler keeps the whole path.
extern "C" {
volatile std::uint8_t g_command[8];
volatile std::uint32_t g_cycles;
}

extern "C" [[noreturn]] void _start() {
  for (std::uint8_t k = 0;; ++k) {
    ih::protocol::ReferenceMsg ref{};
    ref.counter = k;
    ref.position_ref = 1000 * static_cast<std::int32_t>(k);
    ref.enable_request = true;
    ih::protocol::SensorMsg sen{};
    sen.counter = k;
    sen.position = 990 * static_cast<std::int32_t>(k);
    ih::protocol::Payload ref_frame{}, sen_frame{}, out{};
    ih::protocol::encode(ref, ref_frame);
    ih::protocol::encode(sen, sen_frame);
    (void)g_axis.on_frame(ih::protocol::ReferenceMsg::kId, ref_frame, sizeof ref_frame, out);
    if (g_axis.on_frame(ih::protocol::SensorMsg::kId, sen_frame, sizeof sen_frame, out)) {
      for (std::size_t i = 0; i < sizeof out; ++i) g_command[i] = out[i];
      g_cycles = g_cycles + 1u;
    }
  }
}
