#include "imptrack/model/hydraulic.hpp"

namespace imptrack::model {

bool QBox::contains(const Q& q) const {
  return q.beta >= lo.beta && q.beta <= hi.beta && q.ktp >= lo.ktp && q.ktp <= hi.ktp &&
         q.kf >= lo.kf && q.kf <= hi.kf;
}

std::vector<Scenario> box_vertices(const QBox& box) {
  std::vector<Scenario> out;
  for (int i = 0; i < 8; ++i) {
    const Q q{(i & 1) ? box.hi.beta : box.lo.beta, (i & 2) ? box.hi.ktp : box.lo.ktp,
              (i & 4) ? box.hi.kf : box.lo.kf};
    std::string name = "v";  // not "v" + to_string(i): GCC 12 -O3 warns (false -Wrestrict)
    name += std::to_string(i);
    out.push_back({name, q});
  }
  return out;
}

std::vector<Scenario> named_scenarios(std::string_view name) {
  if (name == "min") return {{"min", kQMin}};
  if (name == "nominal") return {{"nominal", kQNominal}};
  if (name == "max") return {{"max", kQMax}};
  if (name == "paper") return {{"min", kQMin}, {"nominal", kQNominal}, {"max", kQMax}};
  auto vertices = box_vertices();
  if (name == "vertices") return vertices;
  for (const auto& v : vertices) {
    if (v.name == name) return {v};
  }
  return {};
}

StateSpace hydraulic_model(const Q& q, const HydraulicConstants& k) {
  StateSpace s;
  s.a << 0.0, 1.0, 0.0,                           //
      0.0, -k.damping / k.mass, k.area / k.mass,  //
      0.0, -4.0 * q.beta * k.area / k.volume, -4.0 * q.beta * q.ktp / k.volume;
  s.b << 0.0, 0.0, 4.0 * q.beta * q.kf * k.spool_gain / k.volume;
  s.d << 0.0, -1.0 / k.mass, 0.0;
  s.c << 1.0, 0.0, 0.0;
  return s;
}

}  // namespace imptrack::model
