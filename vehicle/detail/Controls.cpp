#include "vehicle/detail/Controls.h"

#include <algorithm>
#include <cmath>

namespace vehicle {

namespace {
// Moves value toward target by at most rate * h.
double approach(double value, double target, double rate, double h) {
  const double stepMax = rate * h;
  return value + std::clamp(target - value, -stepMax, stepMax);
}
double axis(bool plus, bool minus) { return (plus ? 1.0 : 0.0) - (minus ? 1.0 : 0.0); }
}  // namespace

void updateControls(Controls& c, const KeyState& keys, const DozerSettings& s, double h) {
  OperatorInput in;
  in.keys = keys;
  updateControls(c, in, s, h);
}

void updateControls(Controls& c, const OperatorInput& in, const DozerSettings& s, double h) {
  const KeyState& keys = in.keys;
  c.brake = keys.brake;
  const double lever = in.throttle ? std::clamp(*in.throttle, -1.0, 1.0) : axis(keys.forward, keys.backward);
  const double throttleTarget = keys.brake ? 0.0 : lever;
  // Releasing the throttle or braking cuts drive faster than it builds up, as a governor does.
  const double throttleRate =
      std::fabs(throttleTarget) < std::fabs(c.throttle) ? 3.0 * s.throttleRate : s.throttleRate;
  c.throttle = approach(c.throttle, throttleTarget, throttleRate, h);
  const double steerTarget = in.steer ? std::clamp(*in.steer, -1.0, 1.0) : axis(keys.left, keys.right);
  c.steer = approach(c.steer, steerTarget, s.steerRate, h);
  // The lift command is a valve opening; the hydraulic speed limit itself lives in the dozer.
  // While the depth hold is on, the dozer opens the valve itself (Dozer::driveBlade); the
  // operator's lever rests at 0 and moves from there when a key or a BLADE value takes over.
  c.hold = in.holdDepth.has_value();
  c.holdDepth = c.hold ? *in.holdDepth : 0.0;
  const double liftTarget = c.hold         ? 0.0
                            : in.bladeRate ? std::clamp(*in.bladeRate, -1.0, 1.0)
                                           : axis(keys.bladeUp, keys.bladeDown);
  c.bladeLift = approach(c.bladeLift, liftTarget, 4.0, h);
}

}  // namespace vehicle
