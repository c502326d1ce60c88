#include "vehicle/detail/DozerSettings.h"

#include <cmath>

namespace vehicle {

namespace {
bool positive(double v) { return std::isfinite(v) && v > 0.0; }
}  // namespace

std::string validate(const DozerSettings& s) {
  if (!positive(s.chassisMass) || !positive(s.trackMass) || !positive(s.bladeMass))
    return "vehicle masses must be positive numbers (kg)";
  if (!positive(s.chassisHalfExtents.x()) || !positive(s.chassisHalfExtents.y()) ||
      !positive(s.chassisHalfExtents.z()))
    return "vehicle.chassis_size must be three positive numbers (m)";
  if (!positive(s.trackLength) || !positive(s.trackWidth) || !positive(s.trackHeight))
    return "vehicle.track_length, track_width and track_height must be positive (m)";
  if (!positive(s.trackGauge) || s.trackGauge <= s.trackWidth)
    return "vehicle.track_gauge must be a positive number larger than track_width (m)";
  if (!positive(s.bladeWidth) || !positive(s.bladeHeight) || !positive(s.bladeThickness))
    return "vehicle.blade_width, blade_height and blade_thickness must be positive (m)";
  if (!std::isfinite(s.bladeMinHeight) || !std::isfinite(s.bladeMaxHeight) ||
      s.bladeMinHeight >= s.bladeMaxHeight)
    return "vehicle.blade_min_height must be a number below blade_max_height (m)";
  if (!positive(s.bladeLiftSpeed) || !positive(s.bladeLiftAccel) || !positive(s.bladeLiftMaxTorque))
    return "vehicle blade lift speed, acceleration and torque must be positive";
  if (!positive(s.holdLookahead) || !positive(s.holdBaseline) || !positive(s.holdTimeConstant))
    return "vehicle blade hold look-ahead, baseline and time constant must be positive";
  if (!positive(s.maxBeltSpeed) || !positive(s.maxReverseSpeed))
    return "vehicle.max_speed and max_reverse_speed must be positive (m/s)";
  if (!positive(s.enginePower) || !positive(s.maxTractiveForce) || !positive(s.beltInertiaMass))
    return "vehicle.engine_power, max_tractive_force and belt_inertia_mass must be positive";
  if (!positive(s.throttleRate) || !positive(s.steerRate) || !std::isfinite(s.steerRatio) ||
      s.steerRatio < 0.0 || s.steerRatio > 2.0)
    return "vehicle throttle_rate and steer_rate must be positive, steer_ratio in [0, 2]";
  if (!std::isfinite(s.comForwardOffset) || std::fabs(s.comForwardOffset) > 0.5 * s.trackLength)
    return "vehicle.com_forward_offset must be a number within half the track length (m)";
  if (!s.startPosition.allFinite() || !std::isfinite(s.startHeadingDeg))
    return "vehicle.position and heading_deg must be finite";
  return {};
}

}  // namespace vehicle
