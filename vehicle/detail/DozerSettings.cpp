#include "vehicle/detail/DozerSettings.h"

#include <cmath>

namespace vehicle {

std::string validate(const DozerSettings& s) {
  using namespace params;
  const struct {
    const soil::Parameter& p;
    double v;
  } fields[] = {
      {kChassisMass, s.chassisMass},
      {kTrackMass, s.trackMass},
      {kBladeMass, s.bladeMass},
      {kChassisHeight, s.chassisHeight},
      {kComForwardOffset, s.comForwardOffset},
      {kTrackLength, s.trackLength},
      {kTrackWidth, s.trackWidth},
      {kTrackHeight, s.trackHeight},
      {kTrackGauge, s.trackGauge},
      {kBladeWidth, s.bladeWidth},
      {kBladeHeight, s.bladeHeight},
      {kBladeThickness, s.bladeThickness},
      {kBladeForwardOffset, s.bladeForwardOffset},
      {kArmPivotForwardOffset, s.armPivotForwardOffset},
      {kArmPivotHeight, s.armPivotHeight},
      {kBladeMinHeight, s.bladeMinHeight},
      {kBladeMaxHeight, s.bladeMaxHeight},
      {kBladeLiftSpeed, s.bladeLiftSpeed},
      {kBladeLiftAccel, s.bladeLiftAccel},
      {kBladeLiftMaxTorque, s.bladeLiftMaxTorque},
      {kHoldLookahead, s.holdLookahead},
      {kHoldBaseline, s.holdBaseline},
      {kHoldTimeConstant, s.holdTimeConstant},
      {kMaxBeltSpeed, s.maxBeltSpeed},
      {kMaxReverseSpeed, s.maxReverseSpeed},
      {kEnginePower, s.enginePower},
      {kMaxTractiveForce, s.maxTractiveForce},
      {kBeltInertiaMass, s.beltInertiaMass},
      {kThrottleRate, s.throttleRate},
      {kSteerRate, s.steerRate},
      {kSteerRatio, s.steerRatio},
      {kStartHeading, s.startHeadingDeg},
  };
  for (const auto& f : fields)
    if (std::string problem = soil::check(f.p, f.v, "vehicle"); !problem.empty()) return problem;
  const soil::Range size = positiveRange("m");
  if (!size.contains(s.chassisHalfExtents.x()) || !size.contains(s.chassisHalfExtents.y()) ||
      !size.contains(s.chassisHalfExtents.z()))
    return "vehicle.chassis_size: expected three positive numbers (m)";
  if (s.trackGauge <= s.trackWidth)
    return "vehicle.track_gauge: expected a number larger than track_width (m)";
  if (s.bladeMinHeight >= s.bladeMaxHeight)
    return "vehicle.blade_min_height: expected a number below blade_max_height (m)";
  if (std::fabs(s.comForwardOffset) > 0.5 * s.trackLength)
    return "vehicle.com_forward_offset: expected a number within half the track length (m)";
  if (!s.startPosition.allFinite()) return "vehicle.position: expected finite numbers (m)";
  return {};
}

}  // namespace vehicle
