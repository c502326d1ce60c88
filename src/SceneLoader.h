#pragma once
// Scene loading: a TOML scene file becomes a SceneConfig. See docs/scene-format.md for every
// table and key, its unit, default and meaning.
//
// Design note. Each table is read by one reader that knows its keys: a key read fills its field
// after checking type, finiteness and range, and records the key as known; once a table is read,
// any key left over is an error that suggests the nearest known key (edit distance). So the list
// of accepted keys, the suggestions and sceneKeys() cannot drift apart. Every error is an
// InputError naming the file and the line of the offending key (or of its table when the key is
// missing). Paths in a scene (replay, heightmap) are resolved against the scene file's folder and
// checked at load time, so that a missing file is reported with the line that named it.
//
// The built-in default scene is assets/scenes/default.toml, compiled into the binary; its replay
// (../replays/push.keys) resolves to the compiled-in copy of assets/replays/push.keys, whose path
// is kBuiltinPushReplayPath (Replay::load knows it).
#include <optional>
#include <string>
#include <vector>

#include "src/Scene.h"

namespace soilbox {

/// sourceName that parseScene gives the built-in default scene; relative paths in it resolve
/// into the compiled-in assets ("<builtin>/...").
inline constexpr const char* kBuiltinSceneName = "<default>";

/// Reads and parses a scene file. `settings` ("table.key=VALUE", the command line's --set) set keys
/// over the file's, as if it held them: VALUE is a TOML value (a bare word is a string), and the
/// loader checks them as any key. Throws InputError.
SceneConfig loadScene(const std::string& path, const std::vector<std::string>& settings = {});
/// Parses scene text; `sourceName` names it in errors and is the base of its relative paths.
/// Throws InputError.
SceneConfig parseScene(const std::string& tomlText, const std::string& sourceName,
                       const std::vector<std::string>& settings = {});
/// The built-in default scene (the compiled-in assets/scenes/default.toml), with settings as above.
SceneConfig defaultScene(const std::vector<std::string>& settings = {});
/// The compiled-in text of assets/scenes/default.toml.
const char* defaultSceneText();

/// The knobs a preset sets, and its mode. particleRadius 0 means half the cell size.
struct PresetKnobs {
  Fidelity fidelity;
  double step;               ///< s, simulation.step
  double maxVehicleSubstep;  ///< s, simulation.max_vehicle_substep
  int iterations;            ///< PGS sweeps per step, particles.iterations
  double particleRadius;     ///< m, particles.radius
  double cellSize;           ///< m, terrain.cell_size
};
PresetKnobs presetKnobs(Preset p);
/// "grid", "fast", "balanced", "accurate".
const char* presetName(Preset p);
/// The preset a word names: the four names, and "hybrid" for balanced (what hybrid meant before
/// the presets); none for anything else.
std::optional<Preset> presetNamed(const std::string& word);

/// Applies a preset to a loaded scene (the command line's --fidelity): its mode, and its knobs
/// except those the scene set itself. Throws InputError naming `source` when the grid or the
/// vehicle no longer fits.
void applyPreset(SceneConfig& scene, Preset p, const std::string& source = "--fidelity");

/// Every key a scene may hold, dotted from the top ("name", "terrain.cell_size",
/// "soil.material.loose_density", ...), in the order the loader reads them.
std::vector<std::string> sceneKeys();

}  // namespace soilbox
