#include "src/Regress.h"

#include <toml++/toml.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <ostream>
#include <sstream>
#include <vector>

#include "src/InputError.h"
#include "src/OutputFile.h"
#include "src/Outputs.h"
#include "src/Runner.h"
#include "src/SceneLoader.h"

namespace soilbox {

namespace {

namespace fs = std::filesystem;

std::string resolve(const std::string& base, const std::string& rel) {
  if (rel.empty() || fs::path(rel).is_absolute()) return rel;
  return (fs::path(base).parent_path() / rel).lexically_normal().string();
}

std::string readFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot open the regression cases file");
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string xmlEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      case '\'':
        o += "&apos;";
        break;
      case '\t':
        o += "&#9;";
        break;
      case '\n':
        o += "&#10;";
        break;
      case '\r':
        o += "&#13;";
        break;
      default:
        // XML 1.0 allows no other control character, not even as a reference: shown as \xNN.
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\x%02X", static_cast<unsigned>(static_cast<unsigned char>(c)));
          o += buf;
        } else {
          o += c;
        }
    }
  }
  return o;
}

struct CaseResult {
  double volume = 0.0;
  double relDiff = 0.0;
  double spoilVolume = 0.0, spoilX = 0.0;
  double spoilVolumeDiff = 0.0, spoilXDiff = 0.0;  // relative, as relDiff
  double wallSeconds = 0.0;
  bool pass = false;
  std::string error;
};

}  // namespace

std::vector<RegressCase> loadRegressCases(const std::string& path) {
  return parseRegressCases(readFile(path), path);
}

std::vector<RegressCase> parseRegressCases(const std::string& text, const std::string& path) {
  toml::table root;
  try {
    root = toml::parse(text, path);
  } catch (const toml::parse_error& e) {
    throw InputError(path, static_cast<int>(e.source().begin.line), std::string(e.description()));
  }
  const toml::array* cases = root["case"].as_array();
  if (!cases || cases->empty()) throw InputError(path, 1, "expected one or more [[case]] tables");
  std::vector<RegressCase> out;
  for (const toml::node& node : *cases) {
    const int line = static_cast<int>(node.source().begin.line);
    const toml::table* t = node.as_table();
    if (!t) throw InputError(path, line, "expected [[case]] to be a table");
    RegressCase c;
    static const char* kKeys[] = {"name",
                                  "scene",
                                  "replay",
                                  "duration",
                                  "fidelity",
                                  "expected_volume_m3",
                                  "rel_tolerance",
                                  "expected_spoil_m3",
                                  "expected_spoil_x_m"};
    for (const auto& [key, value] : *t) {
      bool known = false;
      for (const char* k : kKeys) known = known || key.str() == k;
      if (!known)
        throw InputError(path, static_cast<int>(value.source().begin.line),
                         "unknown key '" + std::string(key.str()) +
                             "' in [[case]] (expected one of "
                             "name, scene, replay, duration, fidelity, expected_volume_m3, rel_tolerance, "
                             "expected_spoil_m3, expected_spoil_x_m)");
    }
    const auto str = [&](const char* key, bool required) -> std::string {
      const toml::node* v = t->get(key);
      if (!v) {
        if (required) throw InputError(path, line, std::string("[[case]] needs '") + key + "'");
        return {};
      }
      if (!v->is_string())
        throw InputError(path, static_cast<int>(v->source().begin.line),
                         std::string("expected '") + key + "' to be a string");
      return **v->as_string();
    };
    const auto num = [&](const char* key, double fallback, int* keyLine, int* keyColumn = nullptr) -> double {
      const toml::node* v = t->get(key);
      if (!v) return fallback;
      if (keyLine) *keyLine = static_cast<int>(v->source().begin.line);
      if (keyColumn) *keyColumn = static_cast<int>(v->source().begin.column);
      const std::optional<double> d = v->value<double>();
      if (!d || !std::isfinite(*d))
        throw InputError(path, static_cast<int>(v->source().begin.line),
                         std::string("expected '") + key + "' to be a finite number");
      return *d;
    };
    c.name = str("name", true);
    const std::string scene = str("scene", true);
    c.scene = scene == "default" ? scene : resolve(path, scene);
    c.replay = resolve(path, str("replay", false));
    c.fidelity = str("fidelity", false);
    if (!c.fidelity.empty() && !presetNamed(c.fidelity))
      throw InputError(path, line,
                       "fidelity must be \"grid\", \"fast\", \"balanced\" (or \"hybrid\") or "
                       "\"accurate\", got \"" +
                           c.fidelity + "\"");
    c.duration = num("duration", -1.0, nullptr);
    c.relTolerance = num("rel_tolerance", 1e-9, nullptr);
    if (!(c.relTolerance >= 0.0)) throw InputError(path, line, "rel_tolerance must be >= 0");
    if (!t->get("expected_volume_m3"))
      throw InputError(path, line, "[[case]] needs 'expected_volume_m3' (use 0 and --update to fill it)");
    c.expectedVolume = num("expected_volume_m3", 0.0, &c.expectedLine, &c.expectedColumn);
    for (auto [key, pin] : {std::make_pair("expected_spoil_m3", &c.spoilVolume),
                            std::make_pair("expected_spoil_x_m", &c.spoilX)}) {
      pin->present = t->get(key) != nullptr;
      pin->expected = num(key, 0.0, &pin->line, &pin->column);
    }
    out.push_back(c);
  }
  return out;
}

int runRegress(const std::string& casesPath, const RegressOptions& options, std::ostream& out) {
  const std::vector<RegressCase> cases = loadRegressCases(casesPath);
  // Load every scene and replay first: bad input fails before anything runs or is written.
  struct Prepared {
    SceneConfig scene;
    Replay replay;
    std::string replayName;
  };
  std::vector<Prepared> prepared;
  for (const RegressCase& c : cases) {
    Prepared p{c.scene == "default" ? defaultScene() : loadScene(c.scene), Replay{}, {}};
    RunOptions o;
    if (c.duration >= 0.0) o.duration = c.duration;
    if (!c.fidelity.empty()) applyPreset(p.scene, *presetNamed(c.fidelity), casesPath);
    p.scene = applyOverrides(p.scene, o);
    p.replayName = !c.replay.empty() ? c.replay : p.scene.replayPath;
    if (!p.replayName.empty())
      p.replay = Replay::load(p.replayName);
    else if (c.scene == "default")
      p.replay = Replay::parse(builtinPushReplay(), "<builtin push>");
    prepared.push_back(std::move(p));
  }

  // The JUnit file's location is checked before the first case runs.
  std::unique_ptr<OutputFile> junit;
  if (!options.junitPath.empty()) junit = std::make_unique<OutputFile>(options.junitPath);

  std::vector<CaseResult> results(cases.size());
  char line[256];
  std::snprintf(line, sizeof line, "%-24s %18s %18s %12s %10s  %s\n", "case", "expected_m3", "actual_m3",
                "rel_diff", "wall_s", "result");
  out << line;
  int failures = 0;
  for (std::size_t k = 0; k < cases.size(); ++k) {
    CaseResult& r = results[k];
    RunOptions o;
    o.progress = false;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      const nlohmann::json s =
          runScene(prepared[k].scene, prepared[k].replay, prepared[k].replayName, o, out);
      const auto rel = [](double actual, double e) {
        return e != 0.0 ? std::fabs(actual - e) / std::fabs(e) : std::fabs(actual);
      };
      r.volume = s["final_terrain_volume_m3"].get<double>();
      r.relDiff = rel(r.volume, cases[k].expectedVolume);
      r.spoilVolume = s["spoil"]["volume_m3"].get<double>();
      r.spoilX = s["spoil"]["centroid_x_m"].get<double>();
      r.spoilVolumeDiff =
          cases[k].spoilVolume.present ? rel(r.spoilVolume, cases[k].spoilVolume.expected) : 0.0;
      r.spoilXDiff = cases[k].spoilX.present ? rel(r.spoilX, cases[k].spoilX.expected) : 0.0;
      const double tol = cases[k].relTolerance;
      r.pass = options.update || (r.relDiff <= tol && r.spoilVolumeDiff <= tol && r.spoilXDiff <= tol);
    } catch (const std::exception& e) {
      r.error = e.what();
    }
    r.wallSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!r.pass) ++failures;
    std::snprintf(line, sizeof line, "%-24s %18.9f %18.9f %12.3e %10.2f  %s\n", cases[k].name.c_str(),
                  cases[k].expectedVolume, r.volume, r.relDiff, r.wallSeconds,
                  !r.error.empty() ? "ERROR"
                  : options.update ? "updated"
                  : r.pass         ? "pass"
                                   : "FAIL");
    out << line;
    if (!r.error.empty()) out << "  " << r.error << "\n";
    const RegressCase& c = cases[k];
    if (r.error.empty() && (c.spoilVolume.present || c.spoilX.present)) {
      std::snprintf(line, sizeof line,
                    "  spoil %.9f m^3 at x %.9f m (expected %.9f m^3 at x %.9f m; rel_diff %.3e, %.3e)\n",
                    r.spoilVolume, r.spoilX, c.spoilVolume.expected, c.spoilX.expected, r.spoilVolumeDiff,
                    r.spoilXDiff);
      out << line;
    }
  }
  // Where a scene is pinned in both fidelities, show how far apart the modes are.
  for (std::size_t a = 0; a < cases.size(); ++a)
    for (std::size_t b = a + 1; b < cases.size(); ++b)
      if (cases[a].scene == cases[b].scene && cases[a].replay == cases[b].replay &&
          prepared[a].scene.sim.fidelity != prepared[b].scene.sim.fidelity && results[a].error.empty() &&
          results[b].error.empty()) {
        std::snprintf(line, sizeof line, "mode difference %s vs %s: %.6f m^3 (%.3e relative)\n",
                      cases[a].name.c_str(), cases[b].name.c_str(), results[b].volume - results[a].volume,
                      (results[b].volume - results[a].volume) / results[a].volume);
        out << line;
      }

  if (options.update) {
    // Only the number is replaced, where its value starts: a [[case]] table, an inline table or
    // several cases on one line keep the rest of their text (keys, comments, line ends).
    struct Edit {
      int line, column;
      double value;
    };
    std::vector<Edit> edits;
    for (std::size_t k = 0; k < cases.size(); ++k) {
      if (!results[k].error.empty()) continue;
      edits.push_back({cases[k].expectedLine, cases[k].expectedColumn, results[k].volume});
      if (cases[k].spoilVolume.present)
        edits.push_back({cases[k].spoilVolume.line, cases[k].spoilVolume.column, results[k].spoilVolume});
      if (cases[k].spoilX.present)
        edits.push_back({cases[k].spoilX.line, cases[k].spoilX.column, results[k].spoilX});
    }
    std::sort(edits.begin(), edits.end(), [](const Edit& a, const Edit& b) {
      return a.line != b.line ? a.line < b.line : a.column > b.column;  // each line right to left
    });
    std::istringstream in(readFile(casesPath));
    std::string text, l;
    std::size_t e = 0;
    for (int n = 1; std::getline(in, l); ++n) {
      for (; e < edits.size() && edits[e].line == n; ++e) {
        const std::size_t from = static_cast<std::size_t>(std::max(1, edits[e].column) - 1);
        if (from > l.size()) continue;
        std::size_t to = from;
        while (to < l.size() && std::string(" \t,}]#\r").find(l[to]) == std::string::npos) ++to;
        char buf[64];
        std::snprintf(buf, sizeof buf, "%.12f", edits[e].value);
        l.replace(from, to - from, buf);
      }
      text += l + "\n";
    }
    writeTextFile(casesPath, text);
  }
  if (junit) {
    std::ostringstream x;
    x << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuite name=\"soilbox-regress\" tests=\""
      << cases.size() << "\" failures=\"" << failures << "\">\n";
    for (std::size_t k = 0; k < cases.size(); ++k) {
      x << "  <testcase classname=\"regress\" name=\"" << xmlEscape(cases[k].name) << "\" time=\""
        << results[k].wallSeconds << "\">";
      if (!results[k].pass) {
        std::ostringstream msg;
        if (!results[k].error.empty())
          msg << results[k].error;
        else
          msg << "final volume " << results[k].volume << " m^3, expected " << cases[k].expectedVolume
              << " within " << cases[k].relTolerance << " relative (diff " << results[k].relDiff
              << "); spoil " << results[k].spoilVolume << " m^3 at x " << results[k].spoilX << " m (diffs "
              << results[k].spoilVolumeDiff << ", " << results[k].spoilXDiff << ")";
        x << "<failure message=\"" << xmlEscape(msg.str()) << "\"/>";
      }
      x << "</testcase>\n";
    }
    x << "</testsuite>\n";
    junit->write(x.str());
    junit->commit();
  }
  return failures == 0 ? 0 : 4;
}

}  // namespace soilbox
