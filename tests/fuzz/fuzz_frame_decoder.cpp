// libFuzzer target: the firmware's receive path end to end. The input is a sequence of records
// [selector, length, 8 payload bytes]; each becomes a frame (REFERENCE, SENSOR, COMMAND, STATUS
// or a foreign ID, with a length of 0..15) fed to the codec's decoders, the E2E receiver and the
// axis application (decode + CRC + alive counter + plausibility + supervision + control step +
// encode), in double and in fixed point, with periodic cycles interleaved.
// Invariants checked (a violation traps, which libFuzzer reports as a crash):
//   - every COMMAND the axis emits decodes with a valid CRC;
//   - its valve voltage is within the +-10 V limit;
//   - a frame whose length is not 8 is never accepted by a decoder.
#include <cstddef>
#include <cstdint>

#include "imptrack/app/axis.hpp"
#include "imptrack/fixed.hpp"
#include "imptrack/protocol/e2e.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack_test/axis_params.hpp"

namespace {

using namespace imptrack;
using namespace imptrack::protocol;

template <typename V, typename C>
ControllerParams<V, C, 3, 2> params(const Scaling<3, 2>& s) {
  return convert_params<V, C>(test::axis_params(), s);
}

constexpr std::int32_t kLimitRaw = 20000;  // 10 V / 0.0005 V

template <typename V, typename C>
void drive(const std::uint8_t* data, std::size_t size, const Scaling<3, 2>& s) {
  using AxisT = app::Axis<V, C>;
  typename AxisT::Ctrl ctrl;
  if (AxisT::Ctrl::create(params<V, C>(s), ctrl) != ParamCheck::kOk) __builtin_trap();
  AxisT axis(ctrl, AxisT::make_gains(s), s);
  E2EReceiver rx;
  constexpr std::uint32_t kIds[] = {ReferenceMsg::kId, SensorMsg::kId, CommandMsg::kId,
                                    StatusMsg::kId, 0x123};
  for (std::size_t i = 0; i + 10 <= size; i += 10) {
    const std::uint8_t sel = data[i];
    const std::size_t len = data[i + 1] & 0x0F;
    const std::uint8_t* payload = data + i + 2;
    const std::uint32_t id = kIds[sel % 5];
    SensorMsg sm;
    const DecodeError d = decode(payload, len, sm);
    if (len != kFrameLen && d == DecodeError::kOk) __builtin_trap();
    (void)rx.check((sel & 0x40) == 0, d, sm.counter);
    Payload out{};
    bool sent = false;
    if (sel & 0x80) {
      axis.receive(id, payload, len);
      sent = axis.cycle(out);
    } else {
      sent = axis.on_frame(id, payload, len, out);
    }
    if (sent) {
      CommandMsg c;
      if (decode(out, kFrameLen, c) != DecodeError::kOk) __builtin_trap();
      if (c.valve_voltage > kLimitRaw || c.valve_voltage < -kLimitRaw) __builtin_trap();
    }
    Payload st{};
    axis.make_status(st);
    StatusMsg sm2;
    if (decode(st, kFrameLen, sm2) != DecodeError::kOk) __builtin_trap();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  drive<double, double>(data, size, Scaling<3, 2>::identity());
  const Scaling<3, 2> fixed_scaling{
      {1.0 / 1024, 1.0 / 64, 65536.0}, 1.0 / 1024, 0.25, {0.25, 1.0 / 16}};
  drive<Fixed<24>, Fixed<29>>(data, size, fixed_scaling);
  return 0;
}
