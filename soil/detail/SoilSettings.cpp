#include "soil/detail/SoilSettings.h"

namespace soil {

std::string validate(const SoilSettings& s) {
  using namespace params;
  const SoilMaterial& m = s.material;
  const BekkerParams& b = s.bekker;
  const ExcavationSettings& e = s.excavation;
  const struct {
    const Parameter& p;
    double v;
    const char* table;
  } fields[] = {
      {kLooseDensity, m.looseDensity, "material"},
      {kMaxDensity, m.maxDensity, "material"},
      {kYoungModulus, m.youngModulus, "material"},
      {kPoissonRatio, m.poissonRatio, "material"},
      {kFriction, m.frictionCoefficient, "material"},
      {kReposeAngle, m.reposeAngleDeg, "material"},
      {kBekkerN, b.n, "bekker"},
      {kBekkerKc, b.kc, "bekker"},
      {kBekkerKphi, b.kphi, "bekker"},
      {kCohesion, b.cohesion, "bekker"},
      {kFrictionAngle, b.frictionAngleDeg, "bekker"},
      {kShearModulusK, b.shearModulusK, "bekker"},
      {kElasticStiffness, b.elasticStiffness, "bekker"},
      {kBekkerDamping, b.damping, "bekker"},
      {kAvalancheFraction, s.avalancheFraction, "soil"},
      {kMarginCells, e.marginCells, "excavation"},
      {kToolFrictionAngle, e.toolFrictionAngleDeg, "excavation"},
      {kPushSpeedEps, e.pushSpeedEps, "excavation"},
      {kCascadeReach, e.cascadeReachBladeHeights, "excavation"},
  };
  for (const auto& f : fields)
    if (std::string problem = check(f.p, f.v, f.table); !problem.empty()) return problem;
  if (m.maxDensity < m.looseDensity)
    return "material.max_density: expected a number >= loose_density (" + Range::text(m.looseDensity) +
           " kg/m^3), got " + Range::text(m.maxDensity);
  return {};
}

}  // namespace soil
