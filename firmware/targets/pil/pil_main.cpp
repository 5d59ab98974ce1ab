// The PIL image: the cross-built controller, fed a recorded input sequence through the target
// HAL backend (semihosting), writing the command sequence back. Each input record drives two
// paths, each with its own controller instance:
//   record path  control_cycle(): signals already in controller units -> Controller::step();
//                the per-step instruction count is taken between the imptrack_pil_step_* labels;
//   bus path     bus_cycle(): the record's REFERENCE + SENSOR CAN frames, received through the
//                image's CAN port (semihosting_can_port.hpp), handled by the firmware's run-time
//                (imptrack/app/node.hpp, lockstep mode, as in the SIL) and its application
//                (imptrack/app/axis.hpp) -> the COMMAND frame sent back: the "full cycle".
// tests/pil/pil.py compares every output word and frame with the host build bit for bit and
// counts instructions in a QEMU execution trace; tools/mcu-report collects the figures.
//
// Build flavour (set by firmware/targets/CMakeLists.txt): IMPTRACK_PIL_FIXED selects the
// fixed-point controller with the exact policy (Cortex-M0+ reference image), IMPTRACK_PIL_SHORT
// the same values with the short-coefficient policy (imptrack/arith_short.hpp; the Cortex-M0+
// "short" image), otherwise the float controller (Cortex-M4F).
#include <array>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>

#include "imptrack/app/axis.hpp"
#include "imptrack/app/node.hpp"
#include "imptrack/controller.hpp"
#include "imptrack/hal/semihosting.hpp"
#include "imptrack/targets/pil_format.hpp"
#include "imptrack/targets/record_port.hpp"
#include "imptrack/targets/record_step.hpp"
#include "imptrack/targets/target_params.hpp"
#include "semihosting_can_port.hpp"

#ifndef IMPTRACK_TARGET_NAME
#define IMPTRACK_TARGET_NAME "unknown"
#endif

// Instruction-count probes: global labels (no instruction of their own) at the boundaries of the
// control cycle and of the control step. The memory clobber keeps loads and stores on their side.
#define IMPTRACK_PIL_LABEL(name) asm volatile(".global " #name "\n" #name ":" ::: "memory")

namespace {

namespace ih = imptrack;
namespace semi = imptrack::hal::semihosting;
namespace P = imptrack::targets::params;

#if defined(IMPTRACK_PIL_SHORT)
using Value = P::FixedValue;
using Coef = ih::ShortCoef;
constexpr const auto& kParams = P::kShort;
constexpr ih::pil::Scalar kScalar = ih::pil::Scalar::kFixedShort;
constexpr const auto& kScaling = P::kFixedScaling;
constexpr std::uint32_t kValueFrac = static_cast<std::uint32_t>(Value::frac_bits);
constexpr std::uint32_t kCoefFrac = 0;
#elif defined(IMPTRACK_PIL_FIXED)
using Value = P::FixedValue;
using Coef = P::FixedCoef;
constexpr const auto& kParams = P::kFixed;
constexpr ih::pil::Scalar kScalar = ih::pil::Scalar::kFixed;
constexpr const auto& kScaling = P::kFixedScaling;
constexpr std::uint32_t kValueFrac = static_cast<std::uint32_t>(Value::frac_bits);
constexpr std::uint32_t kCoefFrac = static_cast<std::uint32_t>(Coef::frac_bits);
#else
using Value = float;
using Coef = float;
constexpr const auto& kParams = P::kFloat;
constexpr ih::pil::Scalar kScalar = ih::pil::Scalar::kFloat;
constexpr auto kScaling = ih::Scaling<P::kN, P::kR>::identity();
constexpr std::uint32_t kValueFrac = 0;
constexpr std::uint32_t kCoefFrac = 0;
#endif

constexpr std::size_t kN = P::kN;
using Ctl = ih::Controller<Value, Coef, P::kN, P::kR>;
using Step = ih::targets::RecordStep<Ctl>;
using Input = ih::pil::InputRecord<kN>;
using Axis = ih::app::Axis<Value, Coef>;
static_assert(std::is_same_v<Axis::Ctrl, Ctl>, "the application axis runs the same controller");
constexpr Axis::Gains kGains = Axis::make_gains(kScaling);

// The bus path's application object is built entirely at compile time (controller parameters
// validated by a static_assert, gains computed in double by the compiler): no floating-point
// start-up code, which on the FPU-less target would pull in the soft-double library.
constexpr Ctl make_bus_controller() {
  Ctl c;
  if (Ctl::create(kParams, c) != ih::ParamCheck::kOk) return Ctl{};
  return c;
}
constexpr bool bus_params_ok() {
  Ctl c;
  return Ctl::create(kParams, c) == ih::ParamCheck::kOk;
}
static_assert(bus_params_ok(), "controller parameters rejected by Controller::create");

Ctl g_controller;                                                // record path (run-time create)
constinit Axis g_axis{make_bus_controller(), kGains, kScaling};  // bus path: the application
using Port = ih::targets::SemihostingCanPort<kN>;
using Clock = ih::targets::RecordClock;
using PilNode = ih::app::Node<Axis, Port, Clock, ih::targets::kPilNodeModes>;
Port g_port;    // the input and output records, and the bus path's frames
Clock g_clock;  // plant time of the records: one period per record
constinit PilNode g_node{g_axis, g_port, g_clock, ih::targets::kPilNodeConfig};

// Forces a step result into a register before the step_end label.
template <typename T>
inline void keep(T v) noexcept {
  if constexpr (ih::is_fixed_v<T>) {
    asm volatile("" ::"r"(v.raw()));
  } else {
    asm volatile("" ::"t"(v));
  }
}

// One control cycle. noipa: exactly one copy, so the labels are unique.
__attribute__((noipa)) void control_cycle(Ctl& c, const Input& in, ih::pil::OutputRecord& out) {
  IMPTRACK_PIL_LABEL(imptrack_pil_cycle_begin);
  Value x[kN];
  Value y;
  Value y_r;
  Step::unpack(in, x, y, y_r);
  Step::supervise(c, in, x);
  IMPTRACK_PIL_LABEL(imptrack_pil_step_begin);
  const Ctl::Output o = c.step(x, y, y_r);
  keep(o.u);
  keep(o.v);
  asm volatile("" ::"r"(o.saturated), "r"(o.held));
  IMPTRACK_PIL_LABEL(imptrack_pil_step_end);
  Step::pack(c, o, out);
  IMPTRACK_PIL_LABEL(imptrack_pil_cycle_end);
}

// The full cycle on the bus path, through the firmware's run-time and application: the node
// receives REFERENCE(k) and SENSOR(k) from the port until it is empty (Node::drain) (decode + CRC
// check each, conversion to controller units, enable request, step, COMMAND(k) conversion + encode
// + CRC, sent to the port). A rejected frame yields no command (the port records an all-zero
// frame).
__attribute__((noipa)) void bus_cycle(PilNode& node) { (void)node.drain(); }

// Cost of one CRC-8 over a frame (data ID + 7 bytes), measured once at start-up by the trace
// counter: decode x2 + encode x1 per bus cycle.
__attribute__((noipa)) std::uint8_t crc_probe(const std::uint8_t (&frame)[8]) {
  return ih::protocol::frame_crc(ih::protocol::SensorMsg::kDataId, frame);
}

// Stack high-water mark of one cycle: paint below the current stack pointer, run the cycle,
// find the deepest overwritten word. Volatile accesses keep the compiler from calling memset.
extern "C" std::uint32_t __stack_limit__[];
constexpr std::uint32_t kPaint = 0xC5C5C5C5u;
constexpr std::size_t kPaintWords = 192;  // 768 bytes, well inside the 1 KiB stack

std::uint32_t measured_cycle(std::uint32_t& max_depth) {
  std::uint32_t* sp;
  asm volatile("mov %0, sp" : "=r"(sp));
  volatile std::uint32_t* lo = sp - kPaintWords;
  if (lo < __stack_limit__) lo = __stack_limit__;
  for (volatile std::uint32_t* p = lo; p < sp; ++p) *p = kPaint;
  control_cycle(g_controller, g_port.input(), g_port.output());
  bus_cycle(g_node);
  volatile std::uint32_t* p = lo;
  while (p < sp && *p == kPaint) ++p;
  const auto depth = static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(sp) -
                                                reinterpret_cast<std::uintptr_t>(p));
  if (depth > max_depth) max_depth = depth;
  return depth;
}

#if defined(IMPTRACK_PIL_SHORT)
// Self-test of the ARMv6-M multiply-accumulate against the portable C++ one: the expected
// results are computed by the compiler (constant evaluation runs the C++ path), the image
// computes them with the hand-written one, including the saturating cases the recorded input
// sequence never reaches.
struct MacVector {
  std::int32_t acc, mant, shift, unit, x;
};
constexpr MacVector kMacVectors[] = {
    {0, 16384, 0, 0, 123456789},
    {0, -32767, 30, 0, -2147483647 - 1},
    {0, 32767, 0, 0, 2147483647},
    {0, -32767, 0, 0, 2147483647},
    {0, 32767, 0, 0, -2147483647 - 1},
    {2147483000, 32767, 0, 0, 2147483647},
    {-2147483000, 32767, 0, 0, -2147483647 - 1},
    {5, 0, 0, 1, 2147483647},
    {2147483647, 0, 0, 1, 1},
    {-2147483647 - 1, 0, 0, 1, -1},
    {-2147483647 - 1, 0, 0, -1, 1},
    {2147483647, 0, 0, -1, -1},
    {0, 0, 0, -1, -2147483647 - 1},
    {12345, -21990, 24, 1, 987654321},
    {-7, 21475, 16, 0, -3},
    {1, 1, 30, 0, 1},
    {0, -1, 30, 0, -1},
    {0, 3, 1, -1, 65535},
    {1000, -32767, 5, 1, -65536},
    {-1000, 32767, 29, -1, 65537},
};
constexpr std::int32_t mac_reference(const MacVector& v) {
  return ih::Arith<Value, Coef>::mac(v.acc, ih::ShortCoef::from_fields(v.mant, v.shift, v.unit),
                                     Value::from_raw(v.x));
}
template <std::size_t... I>
constexpr auto mac_expected(std::index_sequence<I...>) {
  return std::array<std::int32_t, sizeof...(I)>{mac_reference(kMacVectors[I])...};
}
constexpr auto kMacExpected = mac_expected(std::make_index_sequence<std::size(kMacVectors)>{});

// Volatile inputs: the run-time path, not a folded constant.
bool mac_self_test() {
  for (std::size_t i = 0; i < std::size(kMacVectors); ++i) {
    volatile std::int32_t acc = kMacVectors[i].acc;
    volatile std::int32_t x = kMacVectors[i].x;
    const auto c =
        ih::ShortCoef::from_fields(kMacVectors[i].mant, kMacVectors[i].shift, kMacVectors[i].unit);
    if (ih::Arith<Value, Coef>::mac(acc, c, Value::from_raw(x)) != kMacExpected[i]) return false;
  }
  return true;
}
#endif

[[noreturn]] void fail(const char* what) {
  semi::write0("imptrack-pil: FAIL ");
  semi::write0(what);
  semi::write0("\n");
  semi::exit(1);
}

}  // namespace

extern "C" [[noreturn]] void imptrack_target_fatal(const char* what) { fail(what); }

int main() {
  ih::pil::PilHeader h{};
  if (!g_port.open(h)) fail("cannot open pil_input.bin / pil_output.bin");
  if (h.magic != ih::pil::kMagic || h.version != ih::pil::kVersion) fail("bad input header");
  if (h.scalar != static_cast<std::uint32_t>(kScalar) || h.n != P::kN || h.r != P::kR ||
      h.value_frac != kValueFrac || h.coef_frac != kCoefFrac) {
    fail("input was generated for another scalar type or order");
  }
  if (Ctl::create(kParams, g_controller) != ih::ParamCheck::kOk) fail("parameters rejected");
#if defined(IMPTRACK_PIL_SHORT)
  if (!mac_self_test()) fail("multiply-accumulate self-test");
#endif

  std::uint32_t max_depth = 0;
  const std::uint8_t probe_frame[8] = {0, 1, 2, 3, 4, 5, 6, 7};
  if (crc_probe(probe_frame) == crc_probe(probe_frame) + 1) fail("crc");
  g_node.start();  // the boot-up STATUS (counted by the port, not recorded)
  for (std::uint32_t k = 0; k < h.steps; ++k) {
    if (!g_port.next()) fail("short input file");
    (void)measured_cycle(max_depth);
    if (!g_port.commit()) fail("cannot write output");
    g_clock.advance_ns(ih::targets::kRecordPeriodNs);
  }
  g_port.finish();
  semi::write0("imptrack-pil: target=" IMPTRACK_TARGET_NAME " params=");
  semi::write0(ih::targets::kParamsName);
  semi::write0(" steps=");
  semi::write_u32(h.steps);
  semi::write0(" cycle_stack_bytes=");
  semi::write_u32(max_depth);
  semi::write0(" status=ok\n");
  semi::exit(0);
}
