#pragma once
// Operator controls: the keys held at a time become throttle, steering and blade commands that
// follow them at hydraulic/driveline rates instead of jumping.
#include <optional>

#include "vehicle/detail/DozerSettings.h"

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

/// What the operator asks for at an instant: the keys held, and the continuous inputs that have
/// taken an axis over from its keys (a replay's THROTTLE, STEER, BLADE and HOLD lines). An axis
/// with a value set follows the value; without one it follows its keys.
struct OperatorInput {
  KeyState keys;
  std::optional<double> throttle;   ///< -, [-1, 1], + forward; replaces W/S
  std::optional<double> steer;      ///< -, [-1, 1], + left; replaces A/D
  std::optional<double> bladeRate;  ///< -, [-1, 1], + raises (valve opening); replaces Q/E
  /// m, the blade's depth hold: the cutting edge follows the ground ahead this far below it
  /// (negative: above it); replaces Q/E and BLADE while set.
  std::optional<double> holdDepth;
};

/// Rate-limited operator commands.
struct Controls {
  double throttle = 0.0;   ///< -, [-1, 1], + forward
  double steer = 0.0;      ///< -, [-1, 1], + turns left (counter-clockwise seen from above)
  double bladeLift = 0.0;  ///< -, [-1, 1], + raises the blade (unused while hold is on)
  bool brake = false;
  bool hold = false;       ///< the blade's depth hold is on: the dozer sets the lift itself
  double holdDepth = 0.0;  ///< m, cutting edge below the ground ahead while hold is on
};

/// Moves `c` toward the targets the operator asks for, over `h` seconds.
void updateControls(Controls& c, const OperatorInput& in, const DozerSettings& s, double h);
/// The same with the keys alone.
void updateControls(Controls& c, const KeyState& keys, const DozerSettings& s, double h);

}  // namespace vehicle
