#pragma once
// The mass ledger: soil mass is grid mass + particle mass + what left the domain, and it is
// conserved to rounding. Every stage that moves mass out of the grid (into particles, off the
// edge) books it here; check() compares the books with the initial total.
#include <cmath>

namespace soil {

struct MassLedger {
  double initialMass = 0.0;   ///< kg, total at the start of the run
  double particleMass = 0.0;  ///< kg, mass currently held by DEM particles
  double leftDomain = 0.0;    ///< kg, mass that left the grid's extent

  /// Total soil mass given the grid's current mass (kg).
  double total(double gridMass) const { return gridMass + particleMass + leftDomain; }
  /// Relative drift of the total against the initial mass (dimensionless).
  double drift(double gridMass) const {
    return initialMass > 0.0 ? (total(gridMass) - initialMass) / initialMass : 0.0;
  }
};

}  // namespace soil
