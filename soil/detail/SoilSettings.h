#pragma once
// Parameters of the soil module: constant during a run (state lives in HeightGrid and friends).
// SI units throughout; each field states its unit.
#include <string>

#include "soil/detail/Parameter.h"

namespace soil {

/// Bulk material of the soil. Defaults: the source thesis's sand (see docs/reference.md):
/// 1800 kg/m^3, Poisson 0.33, E = 70 MPa, surface friction 0.91.
struct SoilMaterial {
  double looseDensity = 1800.0;       ///< kg/m^3, bulk density of freshly loosened soil
  double maxDensity = 2100.0;         ///< kg/m^3, density at full compaction (no further compaction)
  double youngModulus = 70e6;         ///< Pa
  double poissonRatio = 0.33;         ///< -
  double frictionCoefficient = 0.91;  ///< -, surface (particle) friction, atan = 42.3 deg
  double reposeAngleDeg = 33.0;       ///< deg, angle of repose the grid avalanche relaxes to
};

/// Bekker-Wong pressure-sinkage and Janosi-Hanamoto shear parameters. Defaults: dry sand from
/// Wong, Theory of Ground Vehicles (Land Locomotion Lab data); K, k_e and damping as in Chrono's
/// SCM demos for that soil.
struct BekkerParams {
  double n = 1.1;                  ///< -, sinkage exponent
  double kc = 0.99e3;              ///< N/m^(n+1), cohesive modulus
  double kphi = 1528.43e3;         ///< N/m^(n+2), frictional modulus
  double cohesion = 1.04e3;        ///< Pa
  double frictionAngleDeg = 28.0;  ///< deg, internal friction angle phi
  double shearModulusK = 0.02;     ///< m, Janosi-Hanamoto shear deformation modulus K
  double elasticStiffness = 4e8;   ///< Pa/m, unloading/reloading stiffness k_e
  double damping = 3e4;            ///< Pa s/m, normal damping per unit area
};

/// Failure mechanisms of the bank-cutting term (soil/detail/Excavation.h): Coulomb's planar wedge
/// alone, or the least load of the planar wedge and Terzaghi's log spiral plus Rankine zone.
enum class PassiveFailure { Planar, Least };

/// Grid-mode excavation by a tool (soil/detail/Excavation.h).
struct ExcavationSettings {
  /// cells (multiples of the cell size), footprint margin along the push direction: half a cell
  /// catches the cell centres that a box about as thin as a cell would straddle (numerical choice).
  double marginCells = 0.5;
  /// deg, soil-blade friction angle delta: 2/3 of the dry sand's phi = 28 deg, the usual design
  /// value; Potyondy (1961, Geotechnique 11(4)) measured delta/phi = 0.54-0.76 for sand on steel.
  double toolFrictionAngleDeg = 19.0;
  /// The bank term's mechanisms. Planar by default: the log spiral's lower load leaves the default
  /// push's stalled dozer unable to back out (docs/physics.md), until issue 11 makes that robust.
  PassiveFailure passiveFailure = PassiveFailure::Planar;
  /// m/s, push speed under which the soil's load on the tool is scaled down linearly to zero, so it
  /// never chatters at rest: well under dozing speeds (0.5-1.5 m/s), above a resting body's jitter.
  double pushSpeedEps = 0.05;
  /// -, how far the berm's soil may roll from the blade, in repose run-outs of a blade height
  /// (2 halfExtents.z / tan(repose)): a berm as tall as the blade reaches one, so two keep every
  /// realistic berm in reach and bound the cells examined per step (numerical choice).
  double cascadeReachBladeHeights = 2.0;
};

/// Everything the soil module reads.
struct SoilSettings {
  SoilMaterial material;
  BekkerParams bekker;
  double avalancheFraction = 0.2;  ///< -, share of the excess slope relaxed per step (0, 0.5]
  ExcavationSettings excavation;
};

/// Each field's key and range, for the scene loader and validate() alike.
namespace params {
// [soil.material]
inline constexpr Parameter kLooseDensity{"loose_density", positiveRange("kg/m^3")};
inline constexpr Parameter kMaxDensity{"max_density", positiveRange("kg/m^3")};
inline constexpr Parameter kYoungModulus{"young_modulus", positiveRange("Pa")};
inline constexpr Parameter kPoissonRatio{"poisson_ratio", intervalRange(0.0, false, 0.5, true, "-")};
inline constexpr Parameter kFriction{"friction", nonNegativeRange("-")};
// Below 1 deg the avalanche's cascade would spread a pile over the whole site, cell by cell; no
// soil rests that flat (dry sands 30-35 deg, wet clays above 15 deg).
inline constexpr Parameter kReposeAngle{"repose_angle_deg", intervalRange(1.0, false, 89.0, true, "deg")};
// [soil.bekker]
inline constexpr Parameter kBekkerN{"n", positiveRange("-")};
inline constexpr Parameter kBekkerKc{"kc", nonNegativeRange("N/m^(n+1)")};
inline constexpr Parameter kBekkerKphi{"kphi", positiveRange("N/m^(n+2)")};
inline constexpr Parameter kCohesion{"cohesion", nonNegativeRange("Pa")};
inline constexpr Parameter kFrictionAngle{"friction_angle_deg", intervalRange(0.0, false, 89.0, true, "deg")};
inline constexpr Parameter kShearModulusK{"shear_modulus_k", positiveRange("m")};
inline constexpr Parameter kElasticStiffness{"elastic_stiffness", positiveRange("Pa/m")};
inline constexpr Parameter kBekkerDamping{"damping", nonNegativeRange("Pa s/m")};
// [soil]
inline constexpr Parameter kAvalancheFraction{"avalanche_fraction",
                                              intervalRange(0.0, true, 0.5, false, "-")};
// [soil.excavation]
inline constexpr Parameter kMarginCells{"margin_cells", intervalRange(0.0, false, 2.0, false, "cells")};
inline constexpr Parameter kToolFrictionAngle{"tool_friction_angle_deg",
                                              intervalRange(0.0, false, 45.0, true, "deg")};
inline constexpr Parameter kPushSpeedEps{"push_speed_eps", positiveRange("m/s")};
inline constexpr Parameter kCascadeReach{"cascade_reach_blade_heights",
                                         intervalRange(0.0, true, 20.0, false, "blade heights")};
}  // namespace params

/// Returns an empty string when the settings are usable, else what is wrong (for the loader).
std::string validate(const SoilSettings& s);

}  // namespace soil
