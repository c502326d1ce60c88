#pragma once
// Tracks on soil: the normal and shear forces the grid applies to one track's ground contact.
//
// Design note. The track's ground contact is the flat bottom face of the track frame, sampled as
// rows of patches (about one row per cell along the track, each row cut across the width into
// sub-patches about one cell wide, so that every cell under the track is pressed). Each patch
// presses the cell beneath it, after the SCM model of DLR and Chrono (Krenn & Hirzinger 2009;
// Chrono's SCMTerrain):
//   - sinkage s is measured from the cell's Bekker reference level, along the plate's normal, with
//     the plate taken at each column's centre (on a slope the plate's height at the patch's own
//     sample point would misplace it by far more than the elastic deflection); the trial pressure is elastic,
//     k_e times the penetration below the current surface, and where it exceeds the Bekker-Wong
//     yield pressure (kc / b + kphi) s^n the soil flows plastically: the surface drops so that
//     the elastic part carries exactly the yield pressure. Unloading and reloading below the
//     largest sinkage seen are therefore elastic, and the rut is the memory of that sinkage.
//   - plastic lowering is a mass operation: the column is compacted first (up to the material's
//     maximum density) and what cannot compact is moved to the cells just outside the track's
//     sides (or booked as having left the domain). Mass stays exact.
//   - the pressure acts along the terrain's normal, taken from the Bekker reference surface (the
//     surface before plastic sinkage) so that the rut's own walls do not tilt it;
//   - bedrock is a rigid floor: a stiff damped penalty, and soil never goes below it. Where the
//     plate has reached it, the soil between them is squeezed out sideways, all of it: a film
//     thinner than its sinkage carries no Bekker pressure (kept, it held a fifth of a 40 t load).
//   - a soil contact only pushes; the dashpot's part of the pressure is at most the yield pressure
//     (the soil's rate effects at most double its strength), and where the soil flows the pressure
//     is Bekker's alone.
//   - shear is Janosi-Hanamoto, tau = (c + p tan(phi)) (1 - exp(-|j| / K)), with a 2D shear
//     displacement j per row carried with the belt (it enters at the leading row at zero), so that
//     at a held slip i the steady state is Wong's j(x) = i x and the thrust his closed form. At
//     small slip that law is a stiff spring in j (the vehicle rings on it at ~2.5 Hz); the soil's
//     radiation dashpot rho V_s on the rate of j in the track frame damps it and is zero in steady
//     slip; shear and dashpot together never exceed the Mohr-Coulomb strength c + p tan(phi).
//     Janosi-Hanamoto is the loading curve; a shear increment against j unloads elastically at
//     the curve's initial stiffness (c + p tan(phi)) / K (shearIncrement), so a stopped belt
//     keeps no more stress than the soil's elastic recovery leaves.
//   - compaction resistance: the plastic work of making the rut per metre travelled, charged row
//     by row (each row pays b int p ds from the deepest sinkage ahead of it to its own), which
//     sums to Bekker's R_c = b (kc / b + kphi) z^(n+1) / (n+1) for the rut depth z; it acts
//     horizontally along the track's heading against the travel over the ground (the rut's
//     leading wall is vertical), capped at the force that stops the supported mass in the substep.
//   - soil squeezed out sideways keeps the column's Bekker reference (HeightGrid::squeezeOut), so
//     sinkage counts it and the yield pressure keeps rising with depth. It goes to the first cell
//     beside the track that no patch presses; soil that arrives on a rut, the track's own or a
//     neighbour's, fills it (HeightGrid::addMass) rather than raising the reference: either way
//     round, a mass cycled through a pressed column would ratchet its sinkage up by the cycled
//     amount each substep, and with it the yield pressure, under a plate that does not move.
// Patches are processed in a fixed order; the state (shear displacement per row) is a flat array.
//
// Frames: track frame x forward, y left, z up, origin at the centre of the bottom face. Forces
// and torques are world frame; the torque is about the track frame origin.
#include <Eigen/Geometry>
#include <vector>

#include "soil/detail/HeightGrid.h"
#include "soil/detail/MassLedger.h"
#include "soil/detail/SoilSettings.h"
#include "soil/detail/StateArchive.h"

namespace soil {

/// Kinematic state of a track for one substep.
struct TrackState {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();     ///< track frame in world
  Eigen::Vector3d linearVelocity = Eigen::Vector3d::Zero();   ///< m/s, world, of the frame origin
  Eigen::Vector3d angularVelocity = Eigen::Vector3d::Zero();  ///< rad/s, world
  double beltSpeed = 0.0;  ///< m/s, + drives forward (the ground run moves rearward at this speed)
};

/// What the soil does to a track over one substep.
struct TrackContactResult {
  Eigen::Vector3d force = Eigen::Vector3d::Zero();   ///< N, world, soil on track
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();  ///< N m, world, about the track frame origin
  double meanSinkage =
      0.0;  ///< m, mean depth of the track bottom below the Bekker reference, over patches in contact
  double slip = 0.0;        ///< -, in [-1, 1]: trackSlip(belt speed, ground speed along the track)
  double shearForce = 0.0;  ///< N, longitudinal shear force along the track's +x (thrust)
  double normalLoad = 0.0;  ///< N, sum of the normal forces' magnitudes
  double motionResistance =
      0.0;  ///< N, compaction resistance of the rut's leading wall (>= 0), against the travel
  Eigen::Vector3d shearWorld = Eigen::Vector3d::Zero();       ///< N, world: the shear's part of force
  Eigen::Vector3d resistanceWorld = Eigen::Vector3d::Zero();  ///< N, world: the compaction resistance's part
};

class TrackSoilContact {
 public:
  /// length, width: the contact rectangle (m); cellSize: the grid's dx (m); supportedMass: the
  /// share of the vehicle's mass this track carries (kg), which sets the normal damping.
  TrackSoilContact(const BekkerParams& bekker, const SoilMaterial& material, double length, double width,
                   double cellSize, double supportedMass);

  /// Computes the soil forces on the track for a substep of length h (s) and applies the
  /// plastic deformation to the grid (mass exact; mass pushed off the grid goes to the ledger).
  TrackContactResult step(const TrackState& track, double h, HeightGrid& grid, MassLedger& ledger);

  /// Largest stable substep (s) for a body of `mass` (kg) on this contact: half of the explicit
  /// limit 2 / omega of the elastic contact, omega = sqrt(k_e A / mass).
  double stableSubstep(double mass) const;

  /// Normal damping per unit area (Pa s/m) in use: critical for the supported mass on the elastic
  /// stiffness, or the Bekker parameter's damping where that is larger.
  double damping() const { return damping_; }
  int rows() const { return rows_; }
  int columns() const { return cols_; }
  double length() const { return length_; }
  double width() const { return width_; }
  /// m, shear displacement (longitudinal, lateral) of row r (0 = front), track frame.
  const Eigen::Vector2d& shearDisplacement(int r) const { return shear_[r]; }

  /// The shear memory; restore() expects a contact built from the same settings. Throws std::runtime_error on mismatched data.
  void save(StateWriter& out) const;
  void restore(StateReader& in);

 private:
  // Plastic lowering of cell (i, j) by `drop` (m): compaction first, then what cannot compact goes
  // to the side cell at world point `side` (or off the domain).
  void lowerSurface(int i, int j, double drop, const Eigen::Vector3d& side, HeightGrid& grid,
                    MassLedger& ledger) const;
  // Bekker pressure integrated over sinkage from `top` to `bottom` (m): the horizontal force per
  // unit width (N/m) of a face that presses soil from the one sinkage to the other.
  double wallWork(double top, double bottom) const;
  // Shear displacement after an increment dj (m) from j (m): along Janosi-Hanamoto's curve while
  // loading, elastic at its initial stiffness while unloading.
  Eigen::Vector2d shearIncrement(const Eigen::Vector2d& j, const Eigen::Vector2d& dj) const;
  void transportShear(const std::vector<Eigen::Vector2d>& slipVelocity, const std::vector<char>& rowInContact,
                      double beltSpeed, double h);

  // The stages of step(), in their order.
  struct Frame {                  // what every stage of one substep reads
    Eigen::Matrix3d rot;          // track frame axes in world
    Eigen::Vector3d origin;       // m, track frame origin
    Eigen::Vector3d plateNormal;  // the plate's normal (track +z), world
    double cosTilt = 1.0;         // -, plate normal's z, bounded at kMaxTilt
    double ke = 0.0;              // Pa/m, elastic stiffness
    double patchArea = 0.0;       // m^2
    double dampCoeff = 0.0;       // Pa s/m, the implicit damper's coefficient this substep
  };
  Frame frameOf(const TrackState& track, double h) const;
  double plateHeightAt(const Frame& f, const Eigen::Vector3d& q, const Eigen::Vector2d& c) const;
  Eigen::Vector3d patchPoint(const TrackState& track, int r, int c) const;  // world, sample point
  // The cell under each patch (patchCell_) and their sorted set (cells_).
  void locatePatches(const TrackState& track, const HeightGrid& grid);
  // Normal pass: pressure, plastic flow and the normal force of every patch; the slip velocity
  // of every row in contact.
  void pressPatches(const TrackState& track, const Frame& f, HeightGrid& grid, MassLedger& ledger,
                    TrackContactResult& out);
  void pressPatch(const TrackState& track, const Frame& f, int r, int c, HeightGrid& grid, MassLedger& ledger,
                  TrackContactResult& out);
  // Soil pressure with the dashpot's part (Pa), bounded as the design note says.
  static double dampedSoilPressure(double soilPressure, double dashpot, double yield, bool flowing);
  // World point beside the track where soil squeezed out of a patch's column goes.
  Eigen::Vector3d sidePointOf(const TrackState& track, const HeightGrid& grid, double xr, double yc,
                              const Eigen::Vector3d& p) const;
  // Janosi-Hanamoto shear of every patch in contact; returns the shear's sum in the track frame.
  Eigen::Vector3d applyShear(const TrackState& track, const Frame& f, TrackContactResult& out) const;
  // Bekker's compaction resistance, the plastic work of the rut per metre travelled.
  void applyCompactionResistance(const TrackState& track, const Frame& f, double h, const HeightGrid& grid,
                                 TrackContactResult& out) const;

  BekkerParams bekker_;
  SoilMaterial material_;
  double length_, width_, cellSize_, supportedMass_;
  double damping_;       // Pa s/m
  double bekkerK_;       // Pa/m^n, kc / b + kphi
  double tanPhi_;        // -
  double shearDamping_;  // Pa s/m, radiation dashpot rho V_s on the shear rate
  int rows_, cols_;
  double rowPitch_;                         // m, length of a row along the track
  double colPitch_;                         // m, width of a sub-patch
  std::vector<Eigen::Vector2d> shear_;      // [rows] m, (longitudinal, lateral) shear displacement
  std::vector<Eigen::Vector2d> shearRate_;  // [rows] m/s, change of shear_ over the last substep / h
  // Scratch of one substep (rebuilt by every step(), not state).
  std::vector<int> patchCell_;                 // [rows * cols] cell index under each patch, -1: off the grid
  std::vector<int> cells_;                     // sorted distinct cells of patchCell_
  std::vector<Eigen::Vector2d> slipVelocity_;  // [rows] m/s, belt against ground, track frame
  std::vector<char> rowInContact_;             // [rows]
  std::vector<double> patchPressure_;          // [rows * cols] Pa, < 0: not in contact
  std::vector<double> patchSinkage_;           // [rows * cols] m, plastic sinkage after this substep's flow
  double sinkageSum_ = 0.0;                    // m, over patches in contact
  int patchesInContact_ = 0;
};

/// Slip (-, in [-1, 1]) of a belt running at beltSpeed (m/s, + forward) over ground passing at
/// groundSpeed (m/s, along the track's +x): Wong's slip 1 - v / v_b when the belt is the faster,
/// his skid v_b / v - 1 when the ground is, signed along the faster one; +1 full slip (no ground
/// progress, or the ground moving against the belt), -1 a locked belt sliding; defined for every
/// speed, going to 0 as both fall below 0.05 m/s.
double trackSlip(double beltSpeed, double groundSpeed);

/// Bekker-Wong static sinkage (m) of a plate of width b (m) under pressure p (Pa):
/// z = (p / (kc / b + kphi))^(1/n).
double bekkerSinkage(const BekkerParams& bekker, double width, double pressure);

/// Wong's thrust (N) of a track of length L and width b under normal load W at slip i:
/// (A c + W tan(phi)) (1 - K / (i L) (1 - exp(-i L / K))), A = b L.
double wongThrust(const BekkerParams& bekker, double length, double width, double load, double slip);

}  // namespace soil
