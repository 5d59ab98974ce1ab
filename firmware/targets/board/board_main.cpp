// BOARD PORT SKELETON: a board's main(). The firmware's run-time (imptrack/app/node.hpp) drives
// the axis application (imptrack/app/axis.hpp) over the board's CAN port and timer
// (board_port.hpp, the file to fill in). Built by the cross presets as imptrack_board_<target>.elf
// so it keeps compiling and linking under the firmware rules; it is not run (no hardware behind
// the stubs). Places to change for a board are marked `BOARD:`.
//
// Execution context: main() runs the node in thread mode for ever (Node::run). The interrupt
// handlers below only hand a received frame to the port's queue and advance the clock's tick;
// supervision, the controller step and the encoding never run in an ISR.
#include <cstdint>

#include "board_port.hpp"
#include "imptrack/app/axis.hpp"
#include "imptrack/app/node.hpp"
#include "imptrack/targets/target_params.hpp"

namespace {

namespace ih = imptrack;
namespace P = imptrack::targets::params;

// BOARD: the controller's scalar type for the core: float on an FPU (Cortex-M4F), the short-
// coefficient fixed point without one (Cortex-M0+; imptrack/arith_short.hpp).
#if defined(__ARM_FP)
using Value = float;
using Coef = float;
constexpr const auto& kParams = P::kFloat;
constexpr auto kScaling = ih::Scaling<P::kN, P::kR>::identity();
#else
using Value = P::FixedValue;
using Coef = ih::ShortCoef;
constexpr const auto& kParams = P::kShort;
constexpr const auto& kScaling = P::kFixedScaling;
#endif

using Axis = ih::app::Axis<Value, Coef>;
using Ctl = Axis::Ctrl;

constexpr Ctl make_controller() {
  Ctl c;
  if (Ctl::create(kParams, c) != ih::ParamCheck::kOk) return Ctl{};
  return c;
}
constexpr bool params_ok() {
  Ctl c;
  return Ctl::create(kParams, c) == ih::ParamCheck::kOk;
}
static_assert(params_ok(), "controller parameters rejected by Controller::create");

// BOARD: the run-time's mode. The timer (a cycle per period of the board's cycle timer) needs
// nothing from the bus but the frames; sensor sync (the cycle on SENSOR's arrival, a watchdog of
// 1.5 periods) keeps the cycle in phase with the sensor and needs receive timestamps on
// BoardClock's time base. Only the modes listed here are compiled in.
constexpr std::uint8_t kModes = ih::app::node_mode_bit(ih::app::NodeMode::kTimer) |
                                ih::app::node_mode_bit(ih::app::NodeMode::kSensorSync);
constexpr ih::app::NodeConfig kConfig = [] {
  ih::app::NodeConfig c;
  c.mode = ih::app::NodeMode::kTimer;
  c.period_ns = static_cast<std::int64_t>(1e9 / P::kRateHz + 0.5);  // the design's rate
  c.sensor_timeout_ns = c.period_ns + c.period_ns / 2;
  c.idle_timeout_ns = INT64_MAX;  // a board never leaves its loop because the bus is silent
  c.status_every = 100;           // STATUS heartbeat at 10 Hz at 1 kHz
  c.max_wait_ns = c.period_ns;
  return c;
}();
using BoardNode = ih::app::Node<Axis, ih::board::BoardCanPort, ih::board::BoardClock, kModes>;
static_assert(BoardNode::is_valid(kConfig));
static_assert(kConfig.period_ns % ih::board::BoardClock::kNsPerTick == 0,
              "the control period must be a whole number of clock ticks");

constinit Axis g_axis{make_controller(), Axis::make_gains(kScaling), kScaling};
ih::board::BoardClock g_clock;
ih::board::BoardCanPort g_port{g_clock};
BoardNode g_node{g_axis, g_port, g_clock, kConfig};

}  // namespace

// BOARD: the CAN controller's RX FIFO interrupt. Append it to the vector table in
// common/startup.cpp at the device's IRQ number, and enable it in the NVIC (BoardCanPort::open).
extern "C" __attribute__((used)) void CAN_RX_IRQHandler() {
  ih::hal::CanFrame f;
  // BOARD: read the FIFO head: identifier (standard), DLC into f.len, data bytes into f.data;
  //        release the FIFO entry; repeat while the FIFO is not empty.
  g_port.on_rx_interrupt(f);
}

// The cycle timer's tick (SysTick here, already in the core's vector table). BOARD: a device
// timer instead, if SysTick is used elsewhere; reload value = core clock / tick rate - 1.
extern "C" void SysTick_Handler() { g_clock.on_timer_interrupt(); }

// A fault or a fatal error: the actuator must reach its safe state without this firmware's help.
// The plant side zeroes the valve after 5 periods without a valid COMMAND (its command-loss
// reaction), so stopping to send is safe. BOARD: drive the valve output to its null as well if
// the MCU has one (a DAC / PWM channel), then reset or wait for the watchdog.
extern "C" [[noreturn]] void imptrack_target_fatal(const char*) {
  for (;;) ih::board::BoardClock::wait_for_interrupt();
}

int main() {
  // BOARD: the clock tree (PLL, bus clocks) first, unless the start-up code does it.
  g_clock.init();
  if (!g_port.open().ok()) imptrack_target_fatal("CAN controller");
  // No stop request, no idle timeout, no duration: the timer mode never returns; sensor sync
  // returns when the interface is gone (kBusGone).
  (void)g_node.run([] { return false; });
  imptrack_target_fatal("CAN bus gone");
}
