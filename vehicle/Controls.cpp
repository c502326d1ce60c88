#include "vehicle/Controls.h"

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
  c.brake = keys.brake;
  const double throttleTarget = keys.brake ? 0.0 : axis(keys.forward, keys.backward);
  // Releasing the throttle or braking cuts drive faster than it builds up, as a governor does.
  const double throttleRate = std::fabs(throttleTarget) < std::fabs(c.throttle) ? 3.0 * s.throttleRate
                                                                                 : s.throttleRate;
  c.throttle = approach(c.throttle, throttleTarget, throttleRate, h);
  c.steer = approach(c.steer, axis(keys.left, keys.right), s.steerRate, h);
  // The lift command is a valve opening; the hydraulic speed limit itself lives in the dozer.
  c.bladeLift = approach(c.bladeLift, axis(keys.bladeUp, keys.bladeDown), 4.0, h);
}

}  // namespace vehicle
