// libFuzzer target: the plant-spec reader of imptrack-design (TOML through toml++, JSON through
// nlohmann::json, the tree reader and the expression parser). The input is a whole spec file (any
// bytes), read as TOML and as JSON. Invariants (a violation traps): the reader returns a Spec or
// throws SpecError with a one-line message naming a field, never anything else (no other
// exception, crash, stack overflow or hang); an accepted spec is within the tool's limits and
// consistent (dimensions, box, finite coefficients, a rate in range).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "spec.hpp"

namespace {

using imptrack::design::Spec;
using imptrack::design::SpecError;

void check_accepted(const Spec& s) {
  using namespace imptrack::design;
  const std::size_t n = s.n(), r = s.r(), l = s.l();
  if (n < 1 || n > kMaxStates || r < 1 || r > kMaxRefOrder || l < 1 || l > kMaxParams)
    __builtin_trap();
  if (s.a.size() != n || s.b.size() != n || s.c.size() != n || s.d.size() != n) __builtin_trap();
  for (const auto& row : s.a) {
    if (row.size() != n) __builtin_trap();
  }
  if (s.ref_x0.size() != r || s.dist_x0.size() != r || s.state_range.size() != n) __builtin_trap();
  if (!s.paper_eps.empty() && s.paper_eps.size() != n + r) __builtin_trap();
  for (const auto& p : s.params) {
    if (!(p.lo <= p.nominal && p.nominal <= p.hi) || !std::isfinite(p.hi - p.lo)) __builtin_trap();
  }
  if (!rate_problem(s, s.rate_hz, false).empty() || (s.delay != 0 && s.delay != 1) ||
      !(s.u_limit > 0))
    __builtin_trap();
  auto finite = [](const MPoly& p) {
    for (const auto& [e, c] : p.terms()) {
      if (!std::isfinite(c.lower()) || !std::isfinite(c.upper())) return false;
    }
    return true;
  };
  for (std::size_t i = 0; i < n; ++i) {
    for (const auto& x : s.a[i]) {
      if (!finite(x)) __builtin_trap();
    }
    if (!finite(s.b[i]) || !finite(s.c[i]) || !finite(s.d[i])) __builtin_trap();
  }
  // The numerical plant at the nominal point is what every analysis starts from.
  const PlantAt p = plant_at(s, s.nominal_t());
  if (p.a.rows() != static_cast<Eigen::Index>(n) || p.b.size() != static_cast<Eigen::Index>(n))
    __builtin_trap();
}

template <typename Parse>
void run(Parse parse, const std::string& text) {
  try {
    check_accepted(parse(text, "fuzz"));
  } catch (const SpecError& e) {
    const std::string m = e.what();
    if (e.field().empty() || m.empty() || m.find('\n') != std::string::npos) __builtin_trap();
  } catch (...) {
    __builtin_trap();  // any other exception escapes the tool's error handling as exit 1 or abort
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  run(imptrack::design::parse_spec_toml, text);
  run(imptrack::design::parse_spec_json, text);
  return 0;
}
