#include "soil/detail/dem/DemSettings.h"

#include <cmath>

namespace soil {

namespace {
std::string checkMaterial(const DemMaterial& m, const char* name) {
  if (!(std::isfinite(m.youngModulus) && m.youngModulus > 0.0))
    return std::string(name) + ".youngModulus must be a finite number > 0 Pa";
  if (!(m.poissonRatio >= 0.0 && m.poissonRatio < 0.5))
    return std::string(name) + ".poissonRatio must lie in [0, 0.5)";
  return {};
}
}  // namespace

std::string validate(const DemSettings& s) {
  if (auto e = checkMaterial(s.particle, "particle"); !e.empty()) return e;
  if (auto e = checkMaterial(s.boundary, "boundary"); !e.empty()) return e;
  if (!(std::isfinite(s.particleDensity) && s.particleDensity > 0.0))
    return "particleDensity must be a finite number > 0 kg/m^3";
  if (!(std::isfinite(s.friction) && s.friction >= 0.0)) return "friction must be >= 0";
  if (!(std::isfinite(s.rollingResistance) && s.rollingResistance >= 0.0))
    return "rollingResistance must be >= 0";
  if (!(std::isfinite(s.damping) && s.damping >= 0.0)) return "damping must be >= 0";
  if (!std::isfinite(s.gravity)) return "gravity must be finite";
  if (s.iterations < 1) return "iterations must be >= 1";
  if (!(std::isfinite(s.residualTolerance) && s.residualTolerance >= 0.0))
    return "residualTolerance must be >= 0 m/s";
  if (!(std::isfinite(s.overlapFloor) && s.overlapFloor > 0.0))
    return "overlapFloor must be > 0 m";
  if (!(std::isfinite(s.skin) && s.skin >= 0.0)) return "skin must be >= 0 m";
  return {};
}

double effectiveModulus(const DemMaterial& a, const DemMaterial& b) {
  return 1.0 / ((1.0 - a.poissonRatio * a.poissonRatio) / a.youngModulus +
                (1.0 - b.poissonRatio * b.poissonRatio) / b.youngModulus);
}

}  // namespace soil
