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
  static const struct { const char* name; Key key; } kKeys[] = {
      {"W", Key::W}, {"S", Key::S}, {"A", Key::A}, {"D", Key::D},
      {"Q", Key::Q}, {"E", Key::E}, {"SPACE", Key::Space}};
  for (const auto& k : kKeys)
    if (word == k.name) {
      key = k.key;
      return true;
    }
  return false;
}

void apply(vehicle::KeyState& s, const KeyEvent& e) {
  switch (e.key) {
    case Key::W: s.forward = e.down; break;
    case Key::S: s.backward = e.down; break;
    case Key::A: s.left = e.down; break;
    case Key::D: s.right = e.down; break;
    case Key::Q: s.bladeUp = e.down; break;
    case Key::E: s.bladeDown = e.down; break;
    case Key::Space: s.brake = e.down; break;
  }
}

}  // namespace

Replay Replay::parse(const std::string& text, const std::string& file) {
  std::vector<KeyEvent> events;
  // Line ends: LF, CRLF or a bare CR (old Mac editors), each ends one line.
  std::string normalised;
  normalised.reserve(text.size());
  for (std::size_t k = 0; k < text.size(); ++k) {
    if (text[k] != '\r') normalised += text[k];
    else if (k + 1 >= text.size() || text[k + 1] != '\n') normalised += '\n';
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
      throw InputError(file, lineNo, "expected '<time_s> <KEY> <down|up>', got '" + raw + "'");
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
      throw InputError(file, lineNo, "times must never decrease: " + timeWord + " s comes after " +
                                         lastTimeWord + " s");
    if (!parseKey(keyWord, e.key))
      throw InputError(file, lineNo, "unknown key '" + keyWord + "' (expected W, S, A, D, Q, E or SPACE)");
    if (stateWord == "down") e.down = true;
    else if (stateWord == "up") e.down = false;
    else throw InputError(file, lineNo, "expected 'down' or 'up', got '" + stateWord + "'");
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

vehicle::KeyState Replay::stateAt(double t) const {
  vehicle::KeyState s;
  for (const KeyEvent& e : events_) {
    if (e.time > t) break;
    apply(s, e);
  }
  return s;
}

const char* builtinPushReplay() { return embedded::kPushReplay; }

}  // namespace soilbox
