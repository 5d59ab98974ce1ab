// The scenario catalogue of imptrack-plant: scenario names to q (min, nominal, max and the box's
// vertices v0..v7 of Table 2, model::named_scenarios), the --list specifications (named sets and
// random:N:SEED draws over the box) and the q of one run (--scenario, or an explicit --q).
#pragma once

#include <string>
#include <vector>

#include "imptrack/model/hydraulic.hpp"
#include "imptrack/sil/cli.hpp"
#include "options.hpp"

namespace imptrack::plant {

// The scenarios of a --list spec: comma-separated named sets, or random:N:SEED (N in
// lim::kListCount, uniform over the box, identical on every platform). Exits 2 on a bad spec.
std::vector<model::Scenario> list_scenarios(const std::string& spec,
                                            const imptrack::sil::Checker& ck);

// The q of this run: --q (each parameter within lim::kQFactor of the box) or --scenario (one
// named scenario); fills o.name when not given. Exits 2 on a bad value or name.
model::Q run_q(Options& o, const imptrack::sil::Checker& ck);

}  // namespace imptrack::plant
