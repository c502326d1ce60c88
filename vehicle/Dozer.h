#pragma once
// The tracked dozer: a Bullet rigid-body assembly standing on the soil grid.
//
// Design note. Four Bullet bodies: the chassis, two track frames held to it by fixed joints, and
// the blade (moldboard with its push arms) on a hinge at the arm pivot whose motor follows the
// lift command at a hydraulic speed, acceleration and torque limit, between the travel limits of
// the cutting edge. The belts are not links: each track has a belt speed state driven by a
// driveline (force limit, power limit, belt inertia) against the soil's shear reaction, and the
// soil module (soil::TrackSoilContact) turns belt speed, track pose and the grid into normal and
// shear forces. Nothing touches the ground through Bullet's collision: the bodies collide with
// nothing (collision masks are zero), the grid is the only ground.
//
// One advance(h) is n equal substeps h_v <= min(maxSubstep, the contact's stable substep). Each
// substep: driveline and blade motor, soil forces on the tracks, the pending blade load, then one
// Bullet step stepSimulation(h_v, 0). Bullet's solver order is fixed; nothing reads wall time.
//
// Frames: world z up. Dozer frame x forward, y left, z up; the "track bottom" is the plane of the
// tracks' ground contact.
// This is the vehicle module's one public header (with the settings and controls it includes);
// vehicle/detail/ is the module's own.
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "soil/SoilWorld.h"
#include "vehicle/detail/Controls.h"
#include "vehicle/detail/DozerSettings.h"

namespace vehicle {

/// A box to draw: world pose of its centre, half extents in its own axes.
struct BodyBox {
  enum class Part { Chassis, Track, Blade, Arm };
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Eigen::Vector3d halfExtents = Eigen::Vector3d::Zero();  ///< m
  Part part = Part::Chassis;
};

struct TrackTelemetry {
  double beltSpeed = 0.0;    ///< m/s, + forward
  double slip = 0.0;         ///< -, in [-1, 1], soil::trackSlip (Wong's slip and skid)
  double meanSinkage = 0.0;  ///< m, below the Bekker reference, over patches in contact
  double shearForce = 0.0;   ///< N, longitudinal soil shear on the track (+ = thrust)
};

/// The machine's force balance along its heading (the chassis x axis), N, averaged over the last
/// advance's substeps: every external force on the four bodies, and the rate of change of their
/// momentum. Newton's second law makes them sum to zero, inertia included (see the test).
struct TractionBudget {
  double thrust = 0.0;      ///< the tracks' soil shear (Janosi-Hanamoto), + forward
  double compaction = 0.0;  ///< the tracks' compaction resistance (Bekker R_c), <= 0 when driving
  double bulldozing = 0.0;  ///< the tracks' normal pressure's part: rut walls, banks, slopes
  double grade = 0.0;       ///< gravity, - m g sin(pitch): < 0 climbing
  double blade = 0.0;       ///< the soil's load on the blade
  double hull = 0.0;        ///< particle loads on the chassis and track frames (hybrid)
  double inertia = 0.0;     ///< - d(momentum)/dt: the sum of the six above minus this is zero
  double residual() const { return thrust + compaction + bulldozing + grade + blade + hull + inertia; }
};

struct DozerTelemetry {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< m, chassis centre
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  ///< m/s, chassis centre, world
  double heading = 0.0;                                ///< rad, of the chassis x axis about world z, 0 = +x
  double forwardSpeed = 0.0;                           ///< m/s, chassis velocity along its x axis
  double yawRate = 0.0;                  ///< rad/s, world z component of the chassis angular velocity
  std::array<TrackTelemetry, 2> tracks;  ///< [0] left, [1] right
  double bladeEdgeHeight = 0.0;          ///< m, world z of the cutting edge's midpoint
  double bladeEdgeRelative = 0.0;        ///< m, cutting edge above the track bottom (dozer frame)
  int substeps = 0;                      ///< substeps used in the last advance
  TractionBudget budget;                 ///< N, along the heading, averaged over the last advance
};

class VehicleWorld;

class Dozer {
 public:
  /// Places the dozer resting on the grid surface at s.startPosition (x, y) heading
  /// s.startHeadingDeg, aligned with the local slope and sunk to Bekker's static sinkage of its
  /// weight, so that it starts at rest.
  Dozer(const DozerSettings& s, const soil::SoilSettings& soil, const soil::HeightGrid& grid);
  ~Dozer();
  Dozer(Dozer&&) noexcept;
  Dozer& operator=(Dozer&&) noexcept;
  Dozer(const Dozer&) = delete;
  Dozer& operator=(const Dozer&) = delete;

  /// The most substeps one advance() takes; more needed (a tiny mass, a huge stiffness) throws
  /// std::range_error, which the simulation reports as a divergence of the vehicle stage.
  static constexpr int kMaxSubsteps = 10000;
  /// One step of h (s), split into n equal substeps h_v <= maxSubstep and <= the stable substep
  /// of the track contact. Presses the grid (ruts), books mass pushed off the grid in `ledger`.
  void advance(double h, double maxSubstep, const Controls& c, soil::HeightGrid& grid,
               soil::MassLedger& ledger);
  /// Soil force and torque on the blade (world, about the blade box centre), applied during the
  /// next advance().
  void setBladeLoad(const soil::ToolLoad& load);
  /// The blade box with its velocity (see soil/detail/Tool.h for the axes).
  soil::ToolShape bladeTool() const;
  /// The chassis, left and right track boxes with their velocities, as tools that do not cut
  /// (particles that reach them push on them).
  std::vector<soil::ToolShape> hullTools() const;
  /// Particle loads on hullTools() (same order; world frame, torque about each box centre),
  /// applied during the next advance().
  void setHullLoads(const std::vector<soil::ToolLoad>& loads);
  /// The blade, and the hull boxes when withHull (a scene with particles), as the soil's tool set.
  soil::ToolSet tools(bool withHull) const;
  /// The soil's loads on tools(): the blade's and the hull's, applied during the next advance().
  void setSoilLoads(const soil::ToolLoads& loads);
  DozerTelemetry telemetry() const;
  std::vector<BodyBox> bodyBoxes() const;
  /// FNV-1a hash of every body state, the belt speeds, the lift state and the soil shear state.
  std::uint64_t stateHash() const;
  /// Everything that determines the dozer's future: the Bullet bodies' poses and velocities, the
  /// belts, the hydraulics, the track contacts' memory and the pending soil loads. restore()
  /// expects a dozer built from the same settings (the constructor's pose is overwritten).
  /// Throws std::runtime_error on mismatched data.
  void save(soil::StateWriter& out) const;
  void restore(soil::StateReader& in);
  /// False if any body or driveline state is non-finite.
  bool finite() const;

  /// Largest substep (s) the track contact allows for this dozer.
  double stableSubstep() const;
  double totalMass() const;  ///< kg
  const DozerSettings& settings() const { return settings_; }

 private:
  void substep(double hv, const Controls& c, soil::HeightGrid& grid, soil::MassLedger& ledger);
  void driveBlade(double hv, const Controls& c, const soil::HeightGrid& grid);
  // Valve command ([-1, 1]) of the depth hold: the cutting edge to `depth` (m) below the ground
  // ahead (see DozerSettings::holdLookahead).
  double holdLiftCommand(double depth, const soil::HeightGrid& grid) const;

  DozerSettings settings_;
  std::unique_ptr<VehicleWorld> world_;
  std::vector<soil::TrackSoilContact> contacts_;  // [2] left, right
  std::array<double, 2> beltSpeed_{0.0, 0.0};     // m/s
  std::array<soil::TrackContactResult, 2> lastContact_{};
  double liftSpeed_ = 0.0;  // m/s, cutting-edge speed the hydraulics currently deliver
  TractionBudget budget_;   // accumulated over the current advance's substeps
  int lastSubsteps_ = 0;
  soil::ToolLoad bladeLoad_;
  std::array<soil::ToolLoad, 3> hullLoads_{};  // chassis, left track, right track
  // Blade hinge geometry in the dozer frame: cutting edge relative to the pivot at hinge angle 0
  // is (edgeRadius_ cos(edgePhase_), edgeRadius_ sin(edgePhase_)) in (x, z).
  double edgeRadius_ = 0.0;                 // m
  double edgePhase_ = 0.0;                  // rad
  double angleMin_ = 0.0, angleMax_ = 0.0;  // rad, hinge travel limits
};

}  // namespace vehicle
