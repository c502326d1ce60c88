#include "soil/detail/SoilSettings.h"

#include <cmath>

namespace soil {

namespace {
bool positive(double v) { return std::isfinite(v) && v > 0.0; }
}  // namespace

std::string validate(const SoilSettings& s) {
  const SoilMaterial& m = s.material;
  const BekkerParams& b = s.bekker;
  if (!positive(m.looseDensity)) return "material.loose_density must be a positive number (kg/m^3)";
  if (!positive(m.maxDensity) || m.maxDensity < m.looseDensity)
    return "material.max_density must be a number >= loose_density (kg/m^3)";
  if (!positive(m.youngModulus)) return "material.young_modulus must be a positive number (Pa)";
  if (!std::isfinite(m.poissonRatio) || m.poissonRatio < 0.0 || m.poissonRatio >= 0.5)
    return "material.poisson_ratio must be in [0, 0.5)";
  if (!std::isfinite(m.frictionCoefficient) || m.frictionCoefficient < 0.0)
    return "material.friction must be a number >= 0";
  if (!std::isfinite(m.reposeAngleDeg) || m.reposeAngleDeg <= 0.0 || m.reposeAngleDeg >= 89.0)
    return "material.repose_angle_deg must be in (0, 89) degrees";
  if (!positive(b.n)) return "bekker.n must be a positive number";
  if (!std::isfinite(b.kc) || b.kc < 0.0) return "bekker.kc must be a number >= 0";
  if (!positive(b.kphi)) return "bekker.kphi must be a positive number";
  if (!std::isfinite(b.cohesion) || b.cohesion < 0.0) return "bekker.cohesion must be a number >= 0 (Pa)";
  if (!std::isfinite(b.frictionAngleDeg) || b.frictionAngleDeg < 0.0 || b.frictionAngleDeg >= 89.0)
    return "bekker.friction_angle_deg must be in [0, 89) degrees";
  if (!positive(b.shearModulusK)) return "bekker.shear_modulus_k must be a positive number (m)";
  if (!positive(b.elasticStiffness)) return "bekker.elastic_stiffness must be a positive number (Pa/m)";
  if (!std::isfinite(b.damping) || b.damping < 0.0) return "bekker.damping must be a number >= 0 (Pa s/m)";
  if (!std::isfinite(s.avalancheFraction) || s.avalancheFraction <= 0.0 || s.avalancheFraction > 0.5)
    return "avalanche_fraction must be in (0, 0.5]";
  const ExcavationSettings& e = s.excavation;
  if (!std::isfinite(e.marginCells) || e.marginCells < 0.0 || e.marginCells > 2.0)
    return "excavation.margin_cells must be in [0, 2] cells";
  if (!std::isfinite(e.toolFrictionAngleDeg) || e.toolFrictionAngleDeg < 0.0 ||
      e.toolFrictionAngleDeg >= 45.0)
    return "excavation.tool_friction_angle_deg must be in [0, 45) degrees";
  if (!positive(e.pushSpeedEps)) return "excavation.push_speed_eps must be a positive number (m/s)";
  if (!std::isfinite(e.cascadeReachBladeHeights) || e.cascadeReachBladeHeights <= 0.0 ||
      e.cascadeReachBladeHeights > 20.0)
    return "excavation.cascade_reach_blade_heights must be in (0, 20]";
  return {};
}

}  // namespace soil
