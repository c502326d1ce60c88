#include "src/Replay.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "EmbeddedAssets.h"
#include "src/InputError.h"

namespace soilbox {

namespace {

bool parseKey(const std::string& word, Key& key) {
  static const struct {
    const char* name;
    Key key;
  } kKeys[] = {{"W", Key::W}, {"S", Key::S}, {"A", Key::A},        {"D", Key::D},
               {"Q", Key::Q}, {"E", Key::E}, {"SPACE", Key::Space}};
  for (const auto& k : kKeys)
    if (word == k.name) {
      key = k.key;
      return true;
    }
  return false;
}

// The continuous inputs: name, the range of the value, what the message calls it.
struct InputSpec {
  const char* name;
  Input input;
  double lo, hi;
  const char* what;
};
constexpr InputSpec kInputs[] = {
    {"THROTTLE", Input::Throttle, -1.0, 1.0, "a throttle in [-1, 1]"},
    {"STEER", Input::Steer, -1.0, 1.0, "a steering in [-1, 1] (+ left)"},
    {"BLADE", Input::Blade, -1.0, 1.0, "a blade rate in [-1, 1] (+ up)"},
    {"HOLD", Input::Hold, -1.0, 1.0, "a hold depth in m in [-1, 1] (+ below the ground)"},
};

const InputSpec* inputNamed(const std::string& word) {
  for (const InputSpec& s : kInputs)
    if (word == s.name) return &s;
  return nullptr;
}

// A finite number that is the whole word, or false.
bool parseNumber(const std::string& word, double& value) {
  std::size_t used = 0;
  try {
    value = std::stod(word, &used);
  } catch (const std::exception&) {
    return false;
  }
  return used == word.size() && std::isfinite(value);
}

// A key event leaves its axis to the keys again; BLADE and HOLD replace each other.
void apply(vehicle::OperatorInput& in, const KeyEvent& e) {
  vehicle::KeyState& s = in.keys;
  switch (e.input) {
    case Input::Throttle:
      in.throttle = e.value;
      return;
    case Input::Steer:
      in.steer = e.value;
      return;
    case Input::Blade:
      in.bladeRate = e.value;
      in.holdDepth.reset();
      return;
    case Input::Hold:
      in.holdDepth = e.value;
      in.bladeRate.reset();
      return;
    case Input::None:
      break;
  }
  switch (e.key) {
    case Key::W:
      s.forward = e.down;
      in.throttle.reset();
      break;
    case Key::S:
      s.backward = e.down;
      in.throttle.reset();
      break;
    case Key::A:
      s.left = e.down;
      in.steer.reset();
      break;
    case Key::D:
      s.right = e.down;
      in.steer.reset();
      break;
    case Key::Q:
      s.bladeUp = e.down;
      in.bladeRate.reset();
      in.holdDepth.reset();
      break;
    case Key::E:
      s.bladeDown = e.down;
      in.bladeRate.reset();
      in.holdDepth.reset();
      break;
    case Key::Space:
      s.brake = e.down;
      break;
  }
}

}  // namespace

Replay Replay::parse(const std::string& text, const std::string& file) {
  std::vector<KeyEvent> events;
  // Line ends: LF, CRLF or a bare CR (old Mac editors), each ends one line.
  std::string normalised;
  normalised.reserve(text.size());
  for (std::size_t k = 0; k < text.size(); ++k) {
    if (text[k] != '\r')
      normalised += text[k];
    else if (k + 1 >= text.size() || text[k + 1] != '\n')
      normalised += '\n';
  }
  std::istringstream in(normalised);
  std::string raw;
  int lineNo = 0;
  double lastTime = 0.0;
  std::string lastTimeWord = "0";
  while (std::getline(in, raw)) {
    ++lineNo;
    const std::size_t hash = raw.find('#');
    std::istringstream line(raw.substr(0, hash));
    std::string timeWord, keyWord, stateWord, extra;
    if (!(line >> timeWord)) continue;  // blank or comment-only line
    if (!(line >> keyWord >> stateWord) || (line >> extra))
      throw InputError(
          file, lineNo,
          "expected '<time_s> <KEY> <down|up>' or '<time_s> <INPUT> <value>', got '" + raw + "'");
    KeyEvent e;
    e.line = lineNo;
    std::size_t used = 0;
    try {
      e.time = std::stod(timeWord, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != timeWord.size() || !std::isfinite(e.time))
      throw InputError(file, lineNo, "expected a finite time in seconds, got '" + timeWord + "'");
    if (e.time < 0.0) throw InputError(file, lineNo, "time must be >= 0, got " + timeWord);
    if (e.time < lastTime)
      throw InputError(file, lineNo,
                       "times must never decrease: " + timeWord + " s comes after " + lastTimeWord + " s");
    if (const InputSpec* spec = inputNamed(keyWord)) {
      e.input = spec->input;
      if (!parseNumber(stateWord, e.value) || e.value < spec->lo || e.value > spec->hi)
        throw InputError(
            file, lineNo,
            std::string("expected ") + spec->what + " after " + spec->name + ", got '" + stateWord + "'");
    } else if (!parseKey(keyWord, e.key)) {
      throw InputError(file, lineNo,
                       "unknown key '" + keyWord +
                           "' (expected W, S, A, D, Q, E or SPACE, or THROTTLE, STEER, BLADE or HOLD)");
    } else if (stateWord == "down")
      e.down = true;
    else if (stateWord == "up")
      e.down = false;
    else
      throw InputError(file, lineNo, "expected 'down' or 'up', got '" + stateWord + "'");
    lastTime = e.time;
    lastTimeWord = timeWord;
    events.push_back(e);
  }
  return Replay(std::move(events));
}

Replay Replay::load(const std::string& path) {
  if (path == kBuiltinPushReplayPath) return parse(builtinPushReplay(), path);
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(path, 0, "is a folder; expected a .keys replay file");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot open the replay file (expected a .keys replay file)");
  std::ostringstream ss;
  ss << f.rdbuf();
  return parse(ss.str(), path);
}

vehicle::KeyState Replay::stateAt(double t) const { return inputAt(t).keys; }

vehicle::OperatorInput Replay::inputAt(double t) const {
  vehicle::OperatorInput in;
  for (const KeyEvent& e : events_) {
    if (e.time > t) break;
    apply(in, e);
  }
  return in;
}

const char* builtinPushReplay() { return embedded::kPushReplay; }

}  // namespace soilbox
