#pragma once
// Keyboard replays (.keys): one event a line, `<time_s> <KEY> <down|up>` or
// `<time_s> <INPUT> <value>`, '#' starts a comment, times never decrease. Keys: W S A D Q E SPACE;
// inputs: THROTTLE, STEER, BLADE (each in [-1, 1]) and HOLD (a depth in m). See
// docs/replay-format.md.
#include <string>
#include <vector>

#include "vehicle/Dozer.h"

namespace soilbox {

enum class Key { W, S, A, D, Q, E, Space };
/// The continuous inputs: each takes its axis over from the keys until one of them is used.
enum class Input { None, Throttle, Steer, Blade, Hold };

/// One line of a replay: a key going down or up, or a continuous input set to a value.
struct KeyEvent {
  double time = 0.0;  ///< s
  Key key = Key::W;   ///< the key, when input is None
  bool down = true;
  Input input = Input::None;
  double value = 0.0;  ///< -, the input's value ([-1, 1]; m for Hold)
  int line = 0;        ///< line in the source file
};

class Replay {
 public:
  Replay() = default;
  explicit Replay(std::vector<KeyEvent> events) : events_(std::move(events)) {}

  /// Parses replay text; `file` names it in error messages. Throws InputError.
  static Replay parse(const std::string& text, const std::string& file);
  /// Reads and parses a replay file; kBuiltinPushReplayPath names the compiled-in push.
  /// Throws InputError (missing file, bad line).
  static Replay load(const std::string& path);

  const std::vector<KeyEvent>& events() const { return events_; }
  /// Keys held at time t: every event with time <= t applied in order.
  vehicle::KeyState stateAt(double t) const;
  /// Keys held and the continuous inputs in effect at time t (every event with time <= t).
  vehicle::OperatorInput inputAt(double t) const;
  /// Time of the last event (s), 0 for an empty replay.
  double endTime() const { return events_.empty() ? 0.0 : events_.back().time; }

 private:
  std::vector<KeyEvent> events_;
};

/// Path under which the built-in default scene names its replay ("../replays/push.keys" resolved
/// in the compiled-in assets); Replay::load reads builtinPushReplay() for it.
inline constexpr const char* kBuiltinPushReplayPath = "<builtin>/replays/push.keys";

/// The built-in push replay of the default scene: assets/replays/push.keys, compiled in.
const char* builtinPushReplay();

}  // namespace soilbox
