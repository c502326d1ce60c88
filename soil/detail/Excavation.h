#pragma once
// Excavation by a tool (the blade): which cells it cuts, where the cut soil goes, and the load the
// soil puts on the tool.
//
// Design note. The tool is a rigid oriented box (soil/detail/Tool.h). Its deformation zone is the set of
// cells whose centre lies under the box (its footprint, widened along the push direction by a
// small margin) and whose soil rises above the box's lower boundary there; the soil above that
// boundary is cut. findDeformationZone() answers only that query (which cells, to what height,
// how much mass) so that the grid mode here and the hybrid mode (cut soil becomes particles) share
// it. GridExcavator is the grid mode: it cuts the zone and puts the cut mass, unchanged, into the
// row of cells just beyond the leading face (the berm row); as the tool advances the berm cells
// enter the footprint and are pushed on, so the berm rides ahead.
//
// The berm rolls over itself. Each step the advancing face re-enters berm cells whose whole column
// (up to a blade height of loose soil) lands in the berm row, several hundred kg a step for a
// full-size blade: the avalanche, a bounded share per step between neighbours, is far too slow to
// spread that, and the berm would stand as a thin wall taller than the blade. So the excavator
// itself rolls the soil off: for each berm-row cell that received soil (a source, taken from the
// blade's middle outwards) the soil that lies above the repose cone drawn from its top runs down
// onto the cells ahead of the leading face and beside the blade's ends (never onto the
// footprint), as a real berm spills forward and round the ends into windrows. The source's top
// falls to the level H at which what it gives fills every such cell up to H - tan(repose) r
// (r the distance between centres), rho_0 (h_0 - H) = rho_loose sum max(0, H - h - tan(repose) r),
// solved exactly. It moves mass, never height: removeMass from the source (which drops at its
// own density), addMass at the loose density to each receiver, so both sides of that balance are
// exact and so are the books. The source gives only loose soil (above the bank level), the
// receivers lie within cascadeReachBladeHeights blade heights' worth of repose run-out, and soil
// that rolls past the grid's border goes to ledger.leftDomain (the ground beyond is taken at the
// border cell's height). After this the berm ahead is a repose pile; the avalanche only trims it.
//
// Soil above the blade's top. The source's level is capped at the top edge of the leading face:
// whatever would stand above it falls over the blade into the cell just behind the trailing face
// (the carry-over spill of a real moldboard). With the ends open the windrows bound the berm well
// below the top: a 3.3 m blade cutting 0.15 m holds about 0.7 m of berm after 10 t were cut, and
// nothing spills over; it takes a much lower blade, or a slot that stops the end spill, to reach
// the top.
//
// The load on the tool has two terms, computed per strip of the cutting edge so that a tool cutting
// with one corner feels a yaw torque:
//  - cutting the bank (undisturbed) soil at depth d: the fundamental earthmoving equation of
//    Reece (1964, "The fundamental equation of earth-moving mechanics", Proc. IMechE 179),
//      P = w (gamma d^2 N_gamma + c d N_c),
//    for a flat blade at rake a (face angle from the horizontal), soil-blade friction delta, soil
//    friction phi and cohesion c, with the factors of a failure mechanism (ExcavationSettings::
//    passiveFailure): the planar wedge alone (Planar, the default), or the least load of the
//    planar wedge and the log spiral (Least; the default stays planar until the stalled dozer's
//    back-out is robust with the lower load, issue 11):
//    * the planar wedge (McKyes, "Soil Cutting and Tillage", Elsevier 1985), minimised over the
//      angle b of the failure plane: N_gamma = (cot a + cot b) / (2 D), N_c = (1 + cot b cot(b +
//      phi)) / D, D = cos(a + delta) + sin(a + delta) cot(b + phi). With delta = 0 on a vertical
//      face it is Rankine's K_p / 2 exactly; as delta nears phi it overstates the load badly
//      (Coulomb's K_p = 2 N_gamma is 64 at phi = delta = 39 deg);
//    * Terzaghi's log spiral plus Rankine zone (Terzaghi 1943, "Theoretical Soil Mechanics"; the
//      mechanism of Caquot and Kerisel's tables): from the edge B a log spiral r = r_B exp(theta
//      tan phi) about a centre O runs to C on the Rankine zone's slip line through the face's top
//      A (at 45 - phi/2 below the horizontal), then a straight line at 45 - phi/2 up to the
//      surface; O lies on that slip line above A (so spiral and line join smoothly), at a distance
//      t, the free parameter. The spiral's friction passes through O, so moments about O of the
//      block A, B, spiral, C and the vertical through C give P: the block's weight, Rankine's
//      passive thrust on that vertical, the spiral's cohesion (c r^2 dtheta), P acting at a third
//      of the face (weight) or half (surcharge, cohesion). Minimised over t on a log scale. Against
//      Caquot and Kerisel's coefficients within -2..+9% (tests/test_excavation.cpp); the wedge is
//      the spiral's limit as t grows, so at delta = 0 the least load stays Rankine's.
//    With Least, each term's factor is taken from the one mechanism (and b or t) that minimises
//    the load weighted by the scene's terms. The blade pushes the soil with P at delta from the face
//    normal; it feels P sin(a + delta) horizontally against the push and P cos(a + delta)
//    downwards (upwards when a + delta > 90 deg, the soil dragging up the face). In grid mode the
//    surcharge term q d N_q is left out: the second term carries the berm. In hybrid mode
//    (cuttingLoad) it is in, see below;
//  - pushing the berm: the loose soil piled against the face slides on the soil beneath it, a
//    resistance mu M g with mu = tan(phi). The soil's internal friction angle (BekkerParams::
//    frictionAngleDeg, 28 deg for dry sand) is used rather than material.frictionCoefficient
//    (0.91, a particle-particle surface friction for the DEM): the berm fails by shearing soil on
//    soil, which is what phi measures. This is the "prism pushing" term of dozer draft models
//    (e.g. Zelenin, Balovnev and Kerov, "Machines for Moving the Earth", 1985).
// Both terms are scaled by min(1, v_push / v_eps) with v_push the edge's speed into the soil, so
// the load vanishes continuously at rest, never pushes the tool backwards, and is zero when the
// tool moves away from the soil or is above the surface.
//
// Bank and loose soil. The depth d of the cut is measured to the bank soil, not to the top of the
// berm lying ahead: the excavator keeps, per cell, the level of the bank soil (the initial surface,
// lowered by every cut and by whatever else it finds lowered). Soil above that level is loose (the
// berm, spills); that is what the berm term weighs. A GridExcavator therefore belongs to one grid.
//
// The surcharge in hybrid mode. There the berm is particles, which push on the face through the
// DEM but slide on the grid's smooth surface; their weight on the bank ahead, which in a bed of
// spheres loads the failure wedge and so the passive resistance, would be lost. So cuttingLoad()
// adds Reece's surcharge term, P = w (gamma d^2 N_gamma + c d N_c + q d N_q) (the wedge's
// N_q = (cot a + cot b) / D; the spiral's from q's moment on the block and on Rankine's thrust),
// where q (Pa) is the weight per area of what rests on the mechanism's surface ahead of each
// strip: the particles and the grid's loose soil above the bank whose centres lie over the
// surface's length, d cot a behind the edge to d reach ahead (reach = cot b for the wedge), each
// spread over its own extent along the push (a sphere's diameter, a cell) so that q does not jump
// as a sphere crosses the end. The length needs the mechanism: it is chosen first without q, q
// measured over that length, then chosen again with q (for a vertical smooth blade on level
// ground both give Rankine's passive pressure with surcharge, P = K_p (gamma d^2 / 2 + q d) w).
// The q term acts at half the cut's depth (a uniform pressure), the others at a third.
//
// Leading face. The tool cuts with the face it moves into: the working face (+x) normally, the back
// face when the tool moves backwards (back-blading), so reversing out of a cut is free and a blade
// dragged backwards through soil carries it behind.
#include <vector>

#include "soil/detail/Constants.h"
#include "soil/detail/HeightGrid.h"
#include "soil/detail/MassLedger.h"
#include "soil/detail/SoilSettings.h"
#include "soil/detail/StateArchive.h"
#include "soil/detail/Tool.h"
#include "soil/detail/dem/DemState.h"

namespace soil {

/// One cell of a deformation zone.
struct CutCell {
  int i = 0, j = 0;
  double cutHeight = 0.0;  ///< m, the tool's lower boundary at the cell centre (not below bedrock)
  double mass = 0.0;       ///< kg, soil above cutHeight, as HeightGrid::removeAbove would remove it
};

/// The tool's pushing frame on the xy plane.
struct PushFrame {
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();   ///< m, tool box centre projected on xy
  Eigen::Vector2d along = Eigen::Vector2d::UnitX();   ///< unit, local +x projected: the push direction
  Eigen::Vector2d across = Eigen::Vector2d::UnitY();  ///< unit, z cross along
  double front = 0.0;  ///< m, largest `along` coordinate of the (widened) footprint, from origin
  double back = 0.0;   ///< m, smallest `along` coordinate of the (widened) footprint, from origin
};

/// The cells a tool cuts, in row-major order (j, then i), and the frame they were found in.
struct DeformationZone {
  PushFrame frame;
  std::vector<CutCell> cells;
  double mass = 0.0;  ///< kg, sum of cells[].mass
};

/// The deformation zone of `tool` on `grid`: cells whose centre lies under the box, widened along
/// its local x by `margin` (m) on both faces and, on the trailing face, by the distance the box
/// moved along its x in the step `h` (s), so that a fast tool skips no cell; and whose soil rises
/// above the box's lower boundary at the centre (the cutting-edge height for an upright box, the
/// bottom plane's height for a tilted one).
DeformationZone findDeformationZone(const ToolShape& tool, const HeightGrid& grid, double margin, double h);

/// The cut of a deformation zone: the soil above each cell's cut height, removed from the grid,
/// and where each cell's share of a deposit lands (grid mode and hybrid mode cut alike).
struct ZoneCut {
  std::vector<double> taken;  ///< [zone cells] kg, removed from each cell
  /// [zone cells] index of the berm-row cell one cell size beyond the leading extent, straight
  /// ahead of each cell that gave soil; -1 for a cell that gave none or whose target is off the grid
  std::vector<int> target;
  double mass = 0.0;   ///< kg, sum of taken
  int cellsCut = 0;    ///< cells that gave soil
  double sigma = 1.0;  ///< +1: the tool cuts with its working face, -1 with its back
};

/// Cuts `zone` (findDeformationZone of `tool` on `grid`) with the face the tool moves into (the
/// working face at rest). The berm row lies beyond the footprint, so no target is also cut.
ZoneCut cutZone(const ToolShape& tool, const DeformationZone& zone, HeightGrid& grid);

/// Bearing-capacity style factors of the earthmoving equation for the failure mechanism (planar
/// wedge, or with PassiveFailure::Least also the log spiral) that minimises P = weightTerm *
/// N_gamma + cohesionTerm * N_c + surchargeTerm * N_q (see the note at the top).
struct EarthmovingFactors {
  double nGamma = 0.0;  ///< -, N_gamma
  double nC = 0.0;      ///< -, N_c
  double nQ = 0.0;      ///< -, N_q
  double reach =
      0.0;  ///< -, the failure surface's length ahead of the edge along the surface, per m of depth
  bool logSpiral = false;  ///< the log-spiral mechanism (else the planar wedge) gave the least load
};

/// rake, phi, delta in rad; weightTerm = sum gamma w d^2 (N/m), cohesionTerm = sum c w d (N) and
/// surchargeTerm = sum q w d (N/m) weigh the three factors when choosing the mechanism; with all
/// zero, it minimises N_gamma. mechanisms: the planar wedge alone, or the least of both.
EarthmovingFactors earthmovingFactors(double rake, double phi, double delta, double weightTerm,
                                      double cohesionTerm, double surchargeTerm, PassiveFailure mechanisms);

/// What one excavation step did.
struct ExcavationStep {
  double cutMass = 0;   ///< kg cut this step
  double bermMass = 0;  ///< kg of loose soil in the push zone ahead of the tool
  double cutDepth = 0;  ///< m, mean depth of the cutting edge below the bank ahead, across the edge
  int cellsCut = 0;
  ToolLoad load;  ///< on the tool, world frame, torque about the box centre
};

/// Grid-mode excavation: cut, berm, resistance. Holds the bank level of the grid it works on.
class GridExcavator {
 public:
  explicit GridExcavator(const SoilSettings& s);

  /// Cuts `grid` with `tool`, moves the cut mass ahead of the leading face (mass that would land
  /// outside the grid goes to ledger.leftDomain) and returns the load. h (s) is the step: the
  /// footprint also covers the distance the tool moved during it, so a fast tool skips no cell.
  ExcavationStep step(const ToolShape& tool, HeightGrid& grid, MassLedger& ledger, double h);

  /// Hybrid mode's share of the load: the bank-cutting term alone (the berm is particles there and
  /// loads the tool through the DEM), for the cut `tool` is about to make of `zone` (its
  /// findDeformationZone on `grid`), with the surcharge of `particles` and of the grid's loose soil
  /// on the failure wedge (see the note at the top). Moves no mass; records the cut cells' new
  /// level (the tool's lower boundary) as their bank.
  ToolLoad cuttingLoad(const ToolShape& tool, const HeightGrid& grid, const DeformationZone& zone,
                       const DemState& particles);

  /// Puts share[c] (kg) of each zone cell into its cut's target at the loose density (a cell with no
  /// target on the grid: ledger.leftDomain), then rolls the berm row off (cascade()).
  void depositAhead(const ToolShape& tool, const DeformationZone& zone, const ZoneCut& cut,
                    const std::vector<double>& share, HeightGrid& grid, MassLedger& ledger) const;

  /// Rolls the soil above the repose cone off each source (a berm-row cell index, see the note at
  /// the top) onto the cells ahead of and beside the blade; what stands above the blade's top edge
  /// falls behind it. frame: the zone's push frame; sigma: +1 cutting with the working face, -1
  /// with the back. Soil rolling past the grid's border goes to ledger.leftDomain.
  void cascade(const ToolShape& tool, HeightGrid& grid, MassLedger& ledger, const PushFrame& frame,
               double sigma, std::vector<int> sources) const;

  /// The bank levels (empty before the first cut); restore() checks them against `grid`.
  void save(StateWriter& out) const;
  void restore(StateReader& in, const HeightGrid& grid);

 private:
  // Sizes bank_ to `grid` and takes its surface as the bank on the first call.
  void trackBank(const HeightGrid& grid);

  // Load on the tool cutting with its leading face (sigma = +1 the working face, -1 the back):
  // the cutting term, plus the berm term when withBerm, with the surcharge of `particles` and the
  // loose grid soil on the wedge when particles is not null.
  ToolLoad resistance(const ToolShape& tool, const HeightGrid& grid, const PushFrame& frame, double sigma,
                      bool withBerm, const DemState* particles, ExcavationStep& out) const;

  SoilSettings settings_;
  std::vector<double> bank_;  // [nx*ny] m, top of the bank soil per cell as last seen
};

}  // namespace soil
