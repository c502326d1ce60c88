#pragma once
// The watchdog: a cheap check of the whole state after every step (docs/reliability.md). It
// looks at what a step can break and the steps themselves do not check: finite values in the
// vehicle's bodies, the particles and the grid; the vehicle's and the particles' speeds under a
// physical bound; the machine on the site and above bedrock; and the mass ledger's drift.
// Cost per step: O(1) for the vehicle, the grid (its exact mass sum turns NaN when any cell
// does, and it counts non-finite heights as they change) and the ledger, O(particles) for the particles (the DEM step itself is O(particles)).
#include <optional>
#include <string>

#include "soil/SoilWorld.h"
#include "vehicle/Dozer.h"

namespace soilbox {

class Simulation;

/// The bounds and their reasons (docs/reliability.md, "Watchdog").
struct WatchdogBounds {
  /// m/s, the chassis speed. A dozer's top speed is about 3 m/s (11 km/h); 25 m/s is a fall of
  /// 32 m, which nothing on a site of soil gives: only a blown-up contact or a fall off the site.
  double maxVehicleSpeed = 25.0;
  /// m/s, any particle's speed: 50 m/s is a free fall of 127 m, ten times the blade's tip speed.
  double maxParticleSpeed = 50.0;
  /// -, |relative drift| of the ledger; the steps keep it at exactly 0 (at most 2e-16 seen).
  double maxMassDrift = 1e-9;
};

/// What broke: the stage whose state it is (vehicle, dem, grid, ledger) and the quantity with its
/// value and bound.
struct WatchdogBreach {
  std::string stage;
  std::string what;
};

/// Vehicle: finite bodies, chassis speed, chassis centre on the grid's extent and above the
/// bedrock under it.
std::optional<WatchdogBreach> checkVehicle(const vehicle::Dozer& dozer, const soil::HeightGrid& grid,
                                           const WatchdogBounds& bounds);
/// Particles: finite positions and velocities, speeds under the bound.
std::optional<WatchdogBreach> checkParticles(const soil::DemState& particles, const WatchdogBounds& bounds);
/// Grid: a finite total mass (any non-finite cell mass makes it NaN) and no non-finite height
/// (the grid counts them as they change), both O(1).
std::optional<WatchdogBreach> checkGrid(const soil::HeightGrid& grid);
/// Ledger: a finite drift under the bound.
std::optional<WatchdogBreach> checkLedger(const soil::MassLedger& ledger, double gridMass,
                                          const WatchdogBounds& bounds);

/// All of the above on a simulation's state; the first breach found.
std::optional<WatchdogBreach> checkState(const Simulation& sim, const WatchdogBounds& bounds = {});

}  // namespace soilbox
