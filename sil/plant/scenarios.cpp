// The scenario catalogue (scenarios.hpp).
#include "scenarios.hpp"

#include <random>
#include <sstream>

namespace imptrack::plant {

namespace {

// --list random:N:SEED, strictly: N in [1, 1e6], SEED an unsigned 64-bit integer.
void parse_random_list(const std::string& spec, unsigned long long& n, unsigned long long& seed,
                       const imptrack::sil::Checker& ck) {
  const std::string body = spec.substr(7);
  const auto colon = body.find(':');
  const std::string what = "--list random:N:SEED (N an integer in " +
                           imptrack::sil::range_text(lim::kListCount) +
                           ", SEED an unsigned integer)";
  if (colon == std::string::npos || !imptrack::sil::parse_unsigned(body.substr(0, colon), n) ||
      !imptrack::sil::parse_unsigned(body.substr(colon + 1), seed)) {
    ck.usage(what + ", got '" + spec + "'");
  }
  if (static_cast<double>(n) < lim::kListCount.lo || static_cast<double>(n) > lim::kListCount.hi) {
    ck.usage(what + ", got N = " + body.substr(0, colon));
  }
}

}  // namespace

std::vector<model::Scenario> list_scenarios(const std::string& spec,
                                            const imptrack::sil::Checker& ck) {
  std::vector<model::Scenario> list;
  if (spec.rfind("random:", 0) == 0) {
    unsigned long long n = 0, seed = 0;
    parse_random_list(spec, n, seed, ck);
    std::mt19937_64 gen(seed);
    const model::QBox box;
    // Uniform draws from the 53-bit mantissa: identical on every platform (std::*_distribution
    // is implementation-defined).
    auto u01 = [&] { return static_cast<double>(gen() >> 11) * 0x1.0p-53; };
    list.reserve(n);
    for (unsigned long long i = 0; i < n; ++i) {
      const double a = u01(), b = u01(), c = u01();
      list.push_back(
          {"r" + std::to_string(i),
           {box.lo.beta + a * (box.hi.beta - box.lo.beta),
            box.lo.ktp + b * (box.hi.ktp - box.lo.ktp), box.lo.kf + c * (box.hi.kf - box.lo.kf)}});
    }
  } else {
    std::stringstream names(spec);  // a comma-separated list of sets
    std::string one;
    while (std::getline(names, one, ',')) {
      const auto part = model::named_scenarios(one);
      if (part.empty()) ck.usage("--list: unknown scenario set: '" + one + "'");
      list.insert(list.end(), part.begin(), part.end());
    }
  }
  return list;
}

model::Q run_q(Options& o, const imptrack::sil::Checker& ck) {
  model::Q q{};
  if (!o.q_text.empty()) {
    const auto v = parse_list(o.q_text, 3, "--q", ck);
    q = {v[0], v[1], v[2]};
    const model::QBox box;
    const double f = lim::kQFactor;
    ck.real("--q beta", q.beta, {box.lo.beta / f, box.hi.beta * f, "Pa"});
    ck.real("--q ktp", q.ktp, {0.0, box.hi.ktp * f, "m^3/(s Pa)"});
    ck.real("--q kf", q.kf, {box.lo.kf / f, box.hi.kf * f, ""});
    if (o.name.empty()) o.name = "custom";
  } else {
    const auto s = model::named_scenarios(o.scenario);
    if (s.size() != 1)
      ck.usage("--scenario: unknown or not a single scenario: '" + o.scenario + "'");
    q = s[0].q;
    if (o.name.empty()) o.name = s[0].name;
  }
  return q;
}

}  // namespace imptrack::plant
