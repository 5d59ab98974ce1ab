// Instantiates the controller, the estimator stage and the axis application for every scalar type
// under the firmware compile rules (see tools/cmake/ImptrackFirmwareRules.cmake): if the core ever
// needed exceptions, RTTI, an implicit float-to-double promotion or a narrowing conversion, this
// file would stop compiling.
#include "imptrack/app/axis.hpp"
#include "imptrack/app/node.hpp"
#include "imptrack/arith_short.hpp"
#include "imptrack/controller.hpp"
#include "imptrack/estimator.hpp"
#include "imptrack/fixed.hpp"
#include "imptrack/wide_mul.hpp"

namespace imptrack {

template class Controller<double, double, 3, 2>;
template class Controller<float, float, 3, 2>;
template class Controller<Fixed<24>, Fixed<27>, 3, 2>;
template class Controller<float, float, 1, 1>;
template class Controller<Fixed<20>, Fixed<30>, 4, 3>;
template class Controller<Fixed<23>, ShortCoef, 3, 2>;
template class Controller<Fixed<20>, ShortCoef, 4, 3>;

// the estimator stage: the hydraulic observer (3 states, 2 measured, 1 estimated) and a filtered
// difference of one state (2 estimator states)
template class StateEstimator<double, double, 3, 2, 1>;
template class StateEstimator<float, float, 3, 2, 1>;
template class StateEstimator<Fixed<24>, Fixed<27>, 3, 2, 1>;
template class StateEstimator<float, float, 3, 2, 2>;

template class app::Axis<double, double>;
template class app::Axis<float, float>;
template class app::Axis<Fixed<24>, Fixed<29>>;
template class app::Axis<Fixed<23>, ShortCoef>;
// with the estimator stage (output feedback), as the observer parameter set builds it
template class app::Axis<float, float, 2, StateEstimator<float, float, 3, 2, 1>>;
template class app::Axis<Fixed<25>, Fixed<30>, 2, StateEstimator<Fixed<25>, Fixed<30>, 3, 2, 1>>;

// The run-time over the smallest port and clock that satisfy the HAL's concepts: every mode's
// code (run() included) compiles under the rules whatever a board's port and timer are.
namespace check {
struct Port {
  hal::CanStats stats_{};
  hal::Status send(const hal::CanFrame&) noexcept { return hal::Status::success(); }
  hal::Status receive(hal::CanFrame&, hal::RxInfo&, std::int64_t) noexcept {
    return {hal::Errc::kTimeout, 0, "receive"};
  }
  const hal::CanStats& stats() const noexcept { return stats_; }
  bool is_open() const noexcept { return true; }
};
struct Clock {
  std::int64_t t = 0;
  std::int64_t monotonic_ns() const noexcept { return t; }
  std::int64_t realtime_ns() const noexcept { return t; }
  hal::Status sleep_until(std::int64_t d) noexcept {
    if (d > t) t = d;
    return hal::Status::success();
  }
};
static_assert(hal::CanPort<Port> && hal::Clock<Clock>);
}  // namespace check

template class app::Node<app::Axis<float, float>, check::Port, check::Clock>;
template class app::Node<app::Axis<Fixed<23>, ShortCoef>, check::Port, check::Clock>;

app::NodeExit check_node_run(app::Node<app::Axis<float, float>, check::Port, check::Clock>& n) {
  int polls = 0;
  return n.run([&polls] { return ++polls > 2; });
}

}  // namespace imptrack
