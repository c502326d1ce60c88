#pragma once
// Parameters of the tracked dozer. Defaults describe a mid-size crawler dozer of the 20 t class
// with a 3.3 m semi-U blade (figures of the Caterpillar D6 / Komatsu D65 class from the makers'
// published specification sheets: operating weight about 20 t, track gauge about 1.9 m, shoes
// 0.56 m wide, about 2.7 m of track on the ground, net power about 160 kW, top forward speed
// about 10 km/h). The scene file restates and cites them.
#include <Eigen/Geometry>
#include <limits>
#include <string>

#include "soil/SoilWorld.h"

namespace vehicle {

struct DozerSettings {
  // Masses (kg). Their sum is the operating weight.
  double chassisMass = 15000.0;  ///< kg, frame, engine, cab
  double trackMass = 1800.0;     ///< kg, each track assembly
  double bladeMass = 1400.0;     ///< kg, blade with push arms

  // Chassis box (m), centred above the tracks.
  Eigen::Vector3d chassisHalfExtents{1.9, 0.9, 0.7};  ///< m
  double chassisHeight = 1.25;                        ///< m, chassis centre above the track bottom
  /// m, the whole machine's centre of mass ahead of the tracks' centre (negative: behind). Dozers
  /// are balanced against the blade by the ripper or a rear counterweight; a rigid track whose
  /// load sits ahead of its centre digs its nose in while driving (the front row meets fresh soil
  /// and the rows behind ride unloaded in its rut), so the default sits slightly behind.
  double comForwardOffset = -0.1;

  // Tracks.
  double trackLength = 2.7;  ///< m, length on the ground
  double trackWidth = 0.56;  ///< m, shoe width b
  double trackHeight = 0.9;  ///< m, height of the track frame box
  double trackGauge = 1.9;   ///< m, centre-to-centre distance of the tracks

  // Blade (box of the moldboard) and push arms.
  double bladeWidth = 3.3;             ///< m
  double bladeHeight = 1.3;            ///< m
  double bladeThickness = 0.3;         ///< m
  double bladeForwardOffset = 2.6;     ///< m, blade centre ahead of the chassis centre
  double armPivotForwardOffset = 0.3;  ///< m, push-arm pivot ahead of the chassis centre
  double armPivotHeight = 0.45;        ///< m, pivot above the track bottom
  double bladeMinHeight = -0.4;        ///< m, lowest cutting-edge height below the track bottom
  double bladeMaxHeight = 1.1;         ///< m, highest cutting-edge height above the track bottom
  double bladeLiftSpeed = 0.35;        ///< m/s, hydraulic cutting-edge speed at full command
  double bladeLiftAccel = 1.5;         ///< m/s^2, how fast the lift speed follows the command
  double bladeLiftMaxTorque = 6e5;     ///< N m, lift cylinder limit about the arm pivot
  // Blade depth hold (a replay's HOLD): a grade control that reads the ground at two points
  // ahead of the cutting edge, on the machine's heading, and sets the edge at the asked depth
  // below the line through them (on a uniform slope, exactly the ground under the edge). The
  // nearer point lies beyond the berm a full blade pushes (a 1.3 m pile at a 33 degree repose
  // runs out about 2 m ahead of the moldboard); the time constant is several substeps and
  // shorter than the hydraulics' 0.23 s to full speed (design choices, not measured figures).
  double holdLookahead = 3.0;      ///< m, nearer ground sample ahead of the cutting edge
  double holdBaseline = 1.0;       ///< m, from the nearer ground sample to the farther one
  double holdTimeConstant = 0.15;  ///< s, the edge's height error closes at error / this

  // Driveline (per track).
  double maxBeltSpeed = 2.9;        ///< m/s, top forward speed (about 10.5 km/h)
  double maxReverseSpeed = 3.5;     ///< m/s
  double enginePower = 160e3;       ///< W, net power shared by both tracks
  double maxTractiveForce = 200e3;  ///< N, per-vehicle drawbar limit of the driveline
  double beltInertiaMass = 1500.0;  ///< kg, drivetrain inertia seen at each belt
  double throttleRate = 1.0;        ///< 1/s, throttle ramp (0 to full in 1 s)
  double steerRate = 2.0;           ///< 1/s, steering ramp
  double steerRatio = 0.6;          ///< -, belt speed difference at full steer, share of top speed

  // Initial pose: position of the chassis centre projected to the track bottom, and heading.
  Eigen::Vector3d startPosition{0.0, 0.0, 0.0};  ///< m, z is ignored: placed on the surface
  double startHeadingDeg = 0.0;                  ///< deg, about z, 0 = facing +x
};

/// Each field's key (in the scene's [vehicle] table) and range, for the loader and validate().
namespace params {
using soil::finiteRange;
using soil::positiveRange;
// A body of the machine weighs at least 1 kg: lighter ones (milligrams) ask the vehicle for
// substeps past any bound (its stable substep shrinks with sqrt(mass)) and mean nothing for a dozer.
inline constexpr soil::Range kBodyMass =
    soil::intervalRange(1.0, false, std::numeric_limits<double>::infinity(), true, "kg");
inline constexpr soil::Parameter kChassisMass{"chassis_mass", kBodyMass};
inline constexpr soil::Parameter kTrackMass{"track_mass", kBodyMass};
inline constexpr soil::Parameter kBladeMass{"blade_mass", kBodyMass};
inline constexpr soil::Parameter kChassisHeight{"chassis_height", positiveRange("m")};
inline constexpr soil::Parameter kComForwardOffset{"com_forward_offset", finiteRange("m")};
inline constexpr soil::Parameter kTrackLength{"track_length", positiveRange("m")};
inline constexpr soil::Parameter kTrackWidth{"track_width", positiveRange("m")};
inline constexpr soil::Parameter kTrackHeight{"track_height", positiveRange("m")};
inline constexpr soil::Parameter kTrackGauge{"track_gauge", positiveRange("m")};
inline constexpr soil::Parameter kBladeWidth{"blade_width", positiveRange("m")};
inline constexpr soil::Parameter kBladeHeight{"blade_height", positiveRange("m")};
inline constexpr soil::Parameter kBladeThickness{"blade_thickness", positiveRange("m")};
inline constexpr soil::Parameter kBladeForwardOffset{"blade_forward_offset", positiveRange("m")};
inline constexpr soil::Parameter kArmPivotForwardOffset{"arm_pivot_forward_offset", finiteRange("m")};
inline constexpr soil::Parameter kArmPivotHeight{"arm_pivot_height", finiteRange("m")};
inline constexpr soil::Parameter kBladeMinHeight{"blade_min_height", finiteRange("m")};
inline constexpr soil::Parameter kBladeMaxHeight{"blade_max_height", finiteRange("m")};
inline constexpr soil::Parameter kBladeLiftSpeed{"blade_lift_speed", positiveRange("m/s")};
inline constexpr soil::Parameter kBladeLiftAccel{"blade_lift_accel", positiveRange("m/s^2")};
inline constexpr soil::Parameter kBladeLiftMaxTorque{"blade_lift_max_torque", positiveRange("N m")};
// The depth hold's three are no scene keys: the library's users set them.
inline constexpr soil::Parameter kHoldLookahead{"hold_lookahead", positiveRange("m")};
inline constexpr soil::Parameter kHoldBaseline{"hold_baseline", positiveRange("m")};
inline constexpr soil::Parameter kHoldTimeConstant{"hold_time_constant", positiveRange("s")};
inline constexpr soil::Parameter kMaxBeltSpeed{"max_speed", positiveRange("m/s")};
inline constexpr soil::Parameter kMaxReverseSpeed{"max_reverse_speed", positiveRange("m/s")};
inline constexpr soil::Parameter kEnginePower{"engine_power", positiveRange("W")};
inline constexpr soil::Parameter kMaxTractiveForce{"max_tractive_force", positiveRange("N")};
inline constexpr soil::Parameter kBeltInertiaMass{"belt_inertia_mass", positiveRange("kg")};
inline constexpr soil::Parameter kThrottleRate{"throttle_rate", positiveRange("1/s")};
inline constexpr soil::Parameter kSteerRate{"steer_rate", positiveRange("1/s")};
inline constexpr soil::Parameter kSteerRatio{"steer_ratio", soil::intervalRange(0.0, false, 2.0, false, "-")};
inline constexpr soil::Parameter kStartHeading{"heading_deg", finiteRange("deg")};
}  // namespace params

/// Returns an empty string when the settings are usable, else what is wrong.
std::string validate(const DozerSettings& s);

}  // namespace vehicle
