#pragma once
// Operator controls: the keys held at a time become throttle, steering and blade commands that
// follow them at hydraulic/driveline rates instead of jumping.
#include "vehicle/DozerSettings.h"

namespace vehicle {

/// Keys held down at an instant (the replay's state).
struct KeyState {
  bool forward = false;    ///< W
  bool backward = false;   ///< S
  bool left = false;       ///< A
  bool right = false;      ///< D
  bool bladeUp = false;    ///< Q
  bool bladeDown = false;  ///< E
  bool brake = false;      ///< SPACE
};

/// Rate-limited operator commands.
struct Controls {
  double throttle = 0.0;   ///< -, [-1, 1], + forward
  double steer = 0.0;      ///< -, [-1, 1], + turns left (counter-clockwise seen from above)
  double bladeLift = 0.0;  ///< -, [-1, 1], + raises the blade
  bool brake = false;
};

/// Moves `c` toward the targets the keys ask for, over `h` seconds.
void updateControls(Controls& c, const KeyState& keys, const DozerSettings& s, double h);

}  // namespace vehicle
