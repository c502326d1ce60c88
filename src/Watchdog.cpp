#include "src/Watchdog.h"

#include <cmath>
#include <sstream>

#include "src/Simulation.h"

namespace soilbox {

namespace {

std::string format(const char* what, double value, const char* unit, const char* relation, double bound) {
  std::ostringstream s;
  s.precision(6);
  s << what << " " << value << " " << unit << " " << relation << " " << bound << " " << unit;
  return s.str();
}

bool finite(const Eigen::Vector3d& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

}  // namespace

std::optional<WatchdogBreach> checkVehicle(const vehicle::Dozer& dozer, const soil::HeightGrid& grid,
                                           const WatchdogBounds& b) {
  if (!dozer.finite()) return WatchdogBreach{"vehicle", "a dozer body went non-finite"};
  const vehicle::DozerTelemetry d = dozer.telemetry();
  if (!finite(d.position) || !finite(d.velocity))
    return WatchdogBreach{"vehicle", "the chassis position or velocity went non-finite"};
  const double speed = d.velocity.norm();
  if (speed > b.maxVehicleSpeed)
    return WatchdogBreach{"vehicle",
                          format("the chassis speed", speed, "m/s", "exceeds the bound", b.maxVehicleSpeed)};
  const soil::GridSpec& s = grid.spec();
  const double x1 = s.x0 + s.nx * s.dx, y1 = s.y0 + s.ny * s.dx;
  if (d.position.x() < s.x0 || d.position.x() > x1 || d.position.y() < s.y0 || d.position.y() > y1) {
    std::ostringstream m;
    m << "the dozer left the site: chassis centre at (" << d.position.x() << ", " << d.position.y()
      << ") m, the site spans x in [" << s.x0 << ", " << x1 << "], y in [" << s.y0 << ", " << y1 << "] m";
    return WatchdogBreach{"vehicle", m.str()};
  }
  const double bed = grid.bedrockHeightAt(d.position.x(), d.position.y());
  if (d.position.z() < bed)
    return WatchdogBreach{"vehicle", format("the chassis centre height", d.position.z(), "m",
                                            "is below the bedrock under it at", bed)};
  return std::nullopt;
}

std::optional<WatchdogBreach> checkParticles(const soil::DemState& p, const WatchdogBounds& b) {
  const double limit2 = b.maxParticleSpeed * b.maxParticleSpeed;
  for (std::size_t i = 0; i < p.position.size(); ++i) {
    const double v2 = p.velocity[i].squaredNorm();
    // One comparison per particle in the common case; NaN fails both finite() and v2 <= limit2.
    if (v2 <= limit2 && finite(p.position[i])) continue;
    std::ostringstream m;
    if (!finite(p.position[i]) || !std::isfinite(v2)) {
      m << "particle " << p.id[i] << " went non-finite (position " << p.position[i].transpose()
        << " m, velocity " << p.velocity[i].transpose() << " m/s)";
    } else {
      m << "particle " << p.id[i] << ": "
        << format("speed", std::sqrt(v2), "m/s", "exceeds the bound", b.maxParticleSpeed);
    }
    return WatchdogBreach{"dem", m.str()};
  }
  return std::nullopt;
}

std::optional<WatchdogBreach> checkGrid(const soil::HeightGrid& grid) {
  if (!std::isfinite(grid.totalMass())) return WatchdogBreach{"grid", "a cell's soil mass went non-finite"};
  if (grid.nonFiniteHeights() > 0)
    return WatchdogBreach{"grid", std::to_string(grid.nonFiniteHeights()) + " cell heights went non-finite"};
  return std::nullopt;
}

std::optional<WatchdogBreach> checkLedger(const soil::MassLedger& ledger, double gridMass,
                                          const WatchdogBounds& b) {
  const double drift = ledger.drift(gridMass);
  if (!std::isfinite(drift) || std::fabs(drift) > b.maxMassDrift)
    return WatchdogBreach{
        "ledger", format("the relative mass drift", drift, "(-)", "exceeds the bound", b.maxMassDrift)};
  return std::nullopt;
}

std::optional<WatchdogBreach> checkState(const Simulation& sim, const WatchdogBounds& b) {
  if (const vehicle::Dozer* dozer = sim.dozer())
    if (auto breach = checkVehicle(*dozer, sim.grid(), b)) return breach;
  if (const soil::DemWorld* dem = sim.dem())
    if (auto breach = checkParticles(dem->state(), b)) return breach;
  if (auto breach = checkGrid(sim.grid())) return breach;
  return checkLedger(sim.ledger(), sim.grid().totalMass(), b);
}

}  // namespace soilbox
