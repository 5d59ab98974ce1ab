// The record path of the PIL images, shared by the image and the host reference so both
// execute the same source: one recorded input (signals already in controller units) is unpacked,
// the supervisor action of the record applied (reset / disable / enable), the controller stepped,
// and the output record packed. This is the per-step instruction count's harness, not the
// firmware's control cycle: that one is app::Axis::cycle(), run by app::Node on the bus path
// (REFERENCE + SENSOR frames in, COMMAND out; see record_port.hpp and pil/pil_main.cpp).
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>

#include "imptrack/controller.hpp"
#include "imptrack/fixed.hpp"
#include "imptrack/targets/pil_format.hpp"

namespace imptrack::targets {

template <typename T>
constexpr T from_word(std::uint32_t w) noexcept {
  if constexpr (is_fixed_v<T>) {
    return T::from_raw(static_cast<std::int32_t>(w));
  } else {
    static_assert(sizeof(T) == 4, "float builds only");
    return std::bit_cast<T>(w);
  }
}

template <typename T>
constexpr std::uint32_t to_word(T v) noexcept {
  if constexpr (is_fixed_v<T>) {
    return static_cast<std::uint32_t>(v.raw());
  } else {
    return std::bit_cast<std::uint32_t>(v);
  }
}

template <typename Ctl>
struct RecordStep {
  using Value = decltype(Ctl::Params::u_min);
  static constexpr std::size_t N = Ctl::kPlantOrder;

  // Supervisor part of the cycle (not in the per-step instruction count).
  static void supervise(Ctl& c, const pil::InputRecord<N>& in, const Value (&x)[N]) noexcept {
    if ((in.flags & pil::kFlagReset) != 0) c.reset();
    if ((in.flags & pil::kFlagDisable) != 0) c.disable();
    if ((in.flags & pil::kFlagEnable) != 0) c.enable(x, from_word<Value>(in.u_applied));
  }

  static void unpack(const pil::InputRecord<N>& in, Value (&x)[N], Value& y, Value& y_r) noexcept {
    for (std::size_t j = 0; j < N; ++j) x[j] = from_word<Value>(in.x[j]);
    y = from_word<Value>(in.y);
    y_r = from_word<Value>(in.y_r);
  }

  static void pack(const Ctl& c, const typename Ctl::Output& o, pil::OutputRecord& out) noexcept {
    out.u = to_word(o.u);
    out.v = to_word(o.v);
    out.status = (o.saturated ? pil::kOutSaturated : 0u) | (o.held ? pil::kOutHeld : 0u) |
                 (c.enabled() ? pil::kOutEnabled : 0u);
    out.xc0 = to_word(c.state()[0]);
  }
};

}  // namespace imptrack::targets
