#include "src/SceneLoader.h"

#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iomanip>
#include <limits>
#include <optional>
#include <sstream>
#include <type_traits>
#include <utility>

#include "EmbeddedAssets.h"
#include "soil/SoilWorld.h"
#include "src/Heightmap.h"
#include "src/InputError.h"
#include "src/ParticleFile.h"
#include "src/Replay.h"
#include "src/SurfaceFile.h"
#include "src/TerrainBuilder.h"

namespace soilbox {

namespace {

namespace fs = std::filesystem;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr const char* kBuiltinSceneDir = "<builtin>/scenes";

std::string fmt(double v) {
  std::ostringstream s;
  s << std::setprecision(10) << v;
  return s.str();
}

// The ranges of the library's settings are their soil::Parameter's (one definition for the
// loader and validate()); the loader's own keys (terrain, camera, output) use the same Range.
using soil::Range;

Range finite(const char* unit) { return soil::finiteRange(unit); }
Range positive(const char* unit) { return soil::positiveRange(unit); }
Range nonNegative(const char* unit) { return soil::nonNegativeRange(unit); }
Range interval(double lo, bool loOpen, double hi, bool hiOpen, const char* unit) {
  return soil::intervalRange(lo, loOpen, hi, hiOpen, unit);
}

std::string typeName(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a float";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::table:
      return "a table";
    case toml::node_type::date:
      return "a date";
    case toml::node_type::time:
      return "a time";
    case toml::node_type::date_time:
      return "a date-time";
    case toml::node_type::none:
      break;
  }
  return "nothing";
}

int sourceLine(const toml::source_region& s) { return static_cast<int>(s.begin.line); }

std::size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

std::size_t commonSubsequence(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1, 0);
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = 0;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = a[i - 1] == b[j - 1] ? diagonal + 1 : std::max(row[j], row[j - 1]);
      diagonal = above;
    }
  }
  return row[b.size()];
}

/// What every reader of one scene shares: the file name for errors and the log of known keys.
struct Context {
  std::string file;
  std::vector<std::string>* keyLog = nullptr;
};

/// Reads one TOML table (which may be absent: then every key keeps its default) and remembers
/// which keys it knows, so that finish() can reject the rest.
class TableReader {
 public:
  TableReader(const Context& ctx, const toml::table* table, std::string path, int line)
      : ctx_(ctx), table_(table), path_(std::move(path)), line_(line) {}

  int line() const { return line_; }
  /// Line of the key's value, or of the table when the key is absent.
  int lineOf(const char* key) const {
    const toml::node* n = table_ ? table_->get(key) : nullptr;
    return n ? sourceLine(n->source()) : line_;
  }
  bool has(const char* key) const { return table_ && table_->get(key); }
  std::string name(const char* key) const {
    return "'" + std::string(key) + "' " + (path_.empty() ? "at the top level" : "in [" + path_ + "]");
  }
  [[noreturn]] void fail(int line, const std::string& message) const {
    throw InputError(ctx_.file, line, message);
  }
  [[noreturn]] void failKey(const char* key, const std::string& message) const {
    fail(lineOf(key), name(key) + ": " + message);
  }

  void number(const char* key, double& out, const Range& range) {
    const toml::node* n = find(key);
    if (!n) return;
    double v = 0.0;
    if (const auto* i = n->as_integer())
      v = static_cast<double>(i->get());
    else if (const auto* f = n->as_floating_point())
      v = f->get();
    else
      failKey(key, "expected " + range.describe() + ", got " + typeName(*n));
    if (!range.contains(v)) failKey(key, "expected " + range.describe() + ", got " + fmt(v));
    out = v;
  }

  /// A library setting: its key and range come from its parameter.
  void number(const soil::Parameter& p, double& out) { number(p.key, out, p.range); }
  void integer(const soil::IntParameter& p, int& out) { integer(p.key, out, p.lo, p.hi, p.unit); }

  void integer(const char* key, int& out, int lo, int hi, const char* unit) {
    const toml::node* n = find(key);
    if (!n) return;
    const std::string expected =
        "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (" + unit + ")";
    const auto* i = n->as_integer();
    if (!i) failKey(key, "expected " + expected + ", got " + typeName(*n));
    if (i->get() < lo || i->get() > hi)
      failKey(key, "expected " + expected + ", got " + std::to_string(i->get()));
    out = static_cast<int>(i->get());
  }

  void flag(const char* key, bool& out) {
    const toml::node* n = find(key);
    if (!n) return;
    const auto* b = n->as_boolean();
    if (!b) failKey(key, "expected true or false, got " + typeName(*n));
    out = b->get();
  }

  /// Returns whether the key is present.
  bool text(const char* key, std::string& out) {
    const toml::node* n = find(key);
    if (!n) return false;
    const auto* s = n->as_string();
    if (!s) failKey(key, "expected a string, got " + typeName(*n));
    out = s->get();
    return true;
  }

  template <class E>
  void choice(const char* key, E& out, std::initializer_list<std::pair<const char*, E>> options) {
    std::string expected = "one of";
    for (const auto& o : options)
      expected += std::string(expected.size() > 6 ? ", \"" : " \"") + o.first + "\"";
    const toml::node* n = find(key);
    if (!n) return;
    const auto* s = n->as_string();
    if (!s) failKey(key, "expected " + expected + ", got " + typeName(*n));
    for (const auto& o : options)
      if (s->get() == o.first) {
        out = o.second;
        return;
      }
    failKey(key, "expected " + expected + ", got \"" + s->get() + "\"");
  }

  /// [x, y, z]; with optionalZ, [x, y] is accepted too and leaves z as it was.
  void vector3(const char* key, Eigen::Vector3d& out, const Range& range, bool optionalZ = false) {
    const toml::node* n = find(key);
    if (!n) return;
    const std::string expected =
        std::string(optionalZ ? "an array [x, y] or [x, y, z]" : "an array [x, y, z]") + ", each element " +
        range.describe();
    const auto* a = n->as_array();
    if (!a) failKey(key, "expected " + expected + ", got " + typeName(*n));
    if (a->size() != 3 && !(optionalZ && a->size() == 2))
      failKey(key, "expected " + expected + ", got " + std::to_string(a->size()) + " elements");
    Eigen::Vector3d v = out;
    for (std::size_t k = 0; k < a->size(); ++k) {
      const toml::node& e = *a->get(k);
      double x = 0.0;
      if (const auto* i = e.as_integer())
        x = static_cast<double>(i->get());
      else if (const auto* f = e.as_floating_point())
        x = f->get();
      else
        fail(sourceLine(e.source()), name(key) + ": expected " + expected + ", element " +
                                         std::to_string(k + 1) + " is " + typeName(e));
      if (!range.contains(x))
        fail(sourceLine(e.source()),
             name(key) + ": expected " + expected + ", element " + std::to_string(k + 1) + " is " + fmt(x));
      v[static_cast<int>(k)] = x;
    }
    out = v;
  }

  /// Reader of the sub-table `key` (absent: a reader of nothing that keeps every default).
  TableReader table(const char* key) {
    const toml::node* n = find(key, false);
    const std::string path = path_.empty() ? key : path_ + "." + key;
    if (!n) return TableReader(ctx_, nullptr, path, line_);
    const toml::table* t = n->as_table();
    if (!t) failKey(key, "expected a table [" + path + "], got " + typeName(*n));
    return TableReader(ctx_, t, path, sourceLine(t->source()));
  }

  /// Readers of the tables of the array of tables `key` ([[path.key]]); none when it is absent.
  std::vector<TableReader> tables(const char* key) {
    const toml::node* n = find(key, false);
    const std::string path = path_.empty() ? key : path_ + "." + key;
    std::vector<TableReader> out;
    if (!n) return out;
    const toml::array* a = n->as_array();
    if (!a || !a->is_array_of_tables()) failKey(key, "expected tables [[" + path + "]], got " + typeName(*n));
    for (const toml::node& e : *a) out.emplace_back(ctx_, e.as_table(), path, sourceLine(e.source()));
    return out;
  }

  /// Rejects the first (by line) key that no read asked for, naming the nearest known key.
  void finish() const {
    if (!table_) return;
    const toml::key* unknown = nullptr;
    for (const auto& [k, v] : *table_) {
      if (std::find(known_.begin(), known_.end(), k.str()) != known_.end()) continue;
      if (!unknown || sourceLine(k.source()) < sourceLine(unknown->source())) unknown = &k;
    }
    if (!unknown) return;
    const std::string word(unknown->str());
    // Nearest by edit distance; ties go to the key sharing the most letters in order
    // ('kfi' -> 'kphi' rather than 'kc'), then to the first in reading order.
    std::string nearest;
    std::size_t best = std::numeric_limits<std::size_t>::max(), bestCommon = 0;
    for (const std::string& k : known_) {
      const std::size_t d = editDistance(word, k);
      const std::size_t common = commonSubsequence(word, k);
      if (d < best || (d == best && common > bestCommon)) {
        best = d;
        bestCommon = common;
        nearest = k;
      }
    }
    const bool isTable = table_->get(word)->is_table();
    const std::string where = path_.empty() ? "at the top level" : "in [" + path_ + "]";
    std::string message;
    if (isTable) {
      const std::string prefix = path_.empty() ? "" : path_ + ".";
      message = "unknown table [" + prefix + word + "]; did you mean [" + prefix + nearest + "]?";
    } else {
      message = "unknown key '" + word + "' " + where + "; did you mean '" + nearest + "'?";
    }
    fail(sourceLine(unknown->source()), message);
  }

 private:
  const toml::node* find(const char* key, bool logKey = true) {
    known_.emplace_back(key);
    if (logKey && ctx_.keyLog) ctx_.keyLog->push_back(path_.empty() ? key : path_ + "." + key);
    return table_ ? table_->get(key) : nullptr;
  }

  const Context& ctx_;
  const toml::table* table_;
  std::string path_;
  int line_;
  std::vector<std::string> known_;
};

std::string resolvePath(const std::string& sourceName, const std::string& value) {
  const fs::path p(value);
  if (p.is_absolute()) return p.lexically_normal().string();
  const fs::path base =
      sourceName == kBuiltinSceneName ? fs::path(kBuiltinSceneDir) : fs::path(sourceName).parent_path();
  return (base / p).lexically_normal().string();
}

void readSimulation(TableReader& r, SimulationSettings& s) {
  // The preset first: the knobs the scene leaves out come from it.
  r.choice("fidelity", s.preset,
           {{"grid", Preset::Grid},
            {"fast", Preset::Fast},
            {"balanced", Preset::Balanced},
            {"accurate", Preset::Accurate},
            {"hybrid", Preset::Balanced}});
  const PresetKnobs k = presetKnobs(s.preset);
  s.fidelity = k.fidelity;
  s.step = k.step;
  s.maxVehicleSubstep = k.maxVehicleSubstep;
  // Bounded so that step counts (duration / step, step / substep) stay far inside a long.
  r.number("step", s.step, interval(1e-6, false, 1.0, false, "s"));
  r.number("max_vehicle_substep", s.maxVehicleSubstep, interval(1e-6, false, 1.0, false, "s"));
  s.durationSet = r.has("duration");
  r.number("duration", s.duration, interval(0.0, true, 1e6, false, "s"));
  r.finish();
}

/// Empty when the grid has at least 2 x 2 and at most kMaxGridCells cells, else why not.
std::string gridSizeProblem(const TerrainSettings& t) {
  const double nx = std::round(t.sizeX / t.cellSize);
  const double ny = std::round(t.sizeY / t.cellSize);
  if (nx < 2.0 || ny < 2.0)
    return "a terrain of " + fmt(t.sizeX) + " x " + fmt(t.sizeY) + " m at cell_size " + fmt(t.cellSize) +
           " m has " + fmt(nx) + " x " + fmt(ny) + " cells; expected at least 2 cells along x and y";
  const double cells = nx * ny;
  if (cells > static_cast<double>(kMaxGridCells)) {
    const double gib = cells * kGridBytesPerCell / (1024.0 * 1024.0 * 1024.0);
    const double limitGib =
        static_cast<double>(kMaxGridCells) * kGridBytesPerCell / (1024.0 * 1024.0 * 1024.0);
    return "a terrain of " + fmt(t.sizeX) + " x " + fmt(t.sizeY) + " m at cell_size " + fmt(t.cellSize) +
           " m is a grid of " + fmt(nx) + " x " + fmt(ny) + " = " + fmt(cells) + " cells, about " +
           fmt(std::ceil(gib)) + " GiB at " + std::to_string(kGridBytesPerCell) +
           " bytes per cell; expected at most " + std::to_string(kMaxGridCells) + " cells (" + fmt(limitGib) +
           " GiB): use a larger cell_size or a smaller terrain";
  }
  return {};
}

// A hybrid sphere stands for the soil of about one cell (default radius: half the cell). Spheres
// wider than two cells never spawn: a step's cut, taken cell by cell, is less than one sphere's
// mass, so the cut soil would stay in the grid while the run reports hybrid fidelity.
std::string particleRadiusProblem(const SceneConfig& sc) {
  const double r = sc.particles.hybrid.particleRadius;
  if (sc.sim.fidelity != Fidelity::Hybrid || !(r > sc.terrain.cellSize)) return {};
  return "a particle radius of " + fmt(r) + " m at terrain.cell_size " + fmt(sc.terrain.cellSize) +
         " m; expected particles.radius at most the cell size in hybrid fidelity (a larger sphere "
         "holds more soil than a step's cut and none would spawn)";
}

void checkGridSize(const TableReader& r, const TerrainSettings& t) {
  const char* key = r.has("cell_size") ? "cell_size" : r.has("size_x") ? "size_x" : "size_y";
  const std::string problem = gridSizeProblem(t);
  if (!problem.empty()) r.failKey(key, problem);
}

/// cell_size * 2^52 * 1e-6: how far from 0 (in cells) a double still resolves a millionth of a cell.
constexpr double kCoordinateCells = 4503599627370496.0 * 1e-6;

void readTerrain(TableReader& r, TerrainSettings& t, const std::string& sourceName) {
  r.number("size_x", t.sizeX, positive("m"));
  r.number("size_y", t.sizeY, positive("m"));
  r.number("cell_size", t.cellSize, positive("m"));
  r.number("origin_x", t.originX, finite("m"));
  r.number("origin_y", t.originY, finite("m"));
  r.choice("surface", t.surface,
           {{"flat", SurfaceKind::Flat},
            {"sloped", SurfaceKind::Sloped},
            {"heightmap", SurfaceKind::Heightmap},
            {"bank", SurfaceKind::Bank},
            {"file", SurfaceKind::File}});
  r.number("base_height", t.baseHeight, finite("m"));
  r.number("slope_x_deg", t.slopeXDeg, interval(-85.0, true, 85.0, true, "deg"));
  r.number("slope_y_deg", t.slopeYDeg, interval(-85.0, true, 85.0, true, "deg"));
  std::string heightmap;
  const bool hasHeightmap = r.text("heightmap", heightmap);
  r.number("heightmap_min", t.heightmapMin, finite("m"));
  r.number("heightmap_max", t.heightmapMax, finite("m"));
  std::string surfaceFile;
  const bool hasSurfaceFile = r.text("surface_file", surfaceFile);
  r.number("bank_x", t.bankX, finite("m"));
  r.number("bank_height", t.bankHeight, positive("m"));
  r.number("bank_angle_deg", t.bankAngleDeg, interval(0.0, true, 90.0, true, "deg"));
  r.number("soil_depth", t.soilDepth, positive("m"));
  r.number("density", t.density, positive("kg/m^3"));
  r.finish();

  checkGridSize(r, t);
  // A double resolves x to |x| * 2^-52; the grid needs a millionth of a cell, so coordinates stay
  // within cell_size * 2^52 * 1e-6 (4.5e8 m at 0.1 m cells). Beyond it positions round to whole
  // cells and searches along a cell edge never advance.
  const double reach = std::max({std::fabs(t.originX), std::fabs(t.originX + t.sizeX), std::fabs(t.originY),
                                 std::fabs(t.originY + t.sizeY)});
  const double maxReach = t.cellSize * kCoordinateCells;
  if (!(reach <= maxReach))
    r.failKey(r.has("origin_x")   ? "origin_x"
              : r.has("origin_y") ? "origin_y"
                                  : "size_x",
              "the terrain reaches " + fmt(reach) + " m from the origin, where a double resolves only " +
                  fmt(reach * std::ldexp(1.0, -52)) + " m; expected coordinates within +-" + fmt(maxReach) +
                  " m at cell_size " + fmt(t.cellSize) + " m (a millionth of a cell resolved)");
  if (!(t.heightmapMax > t.heightmapMin))
    r.failKey(r.has("heightmap_max") ? "heightmap_max" : "heightmap_min",
              "expected heightmap_max > heightmap_min, got " + fmt(t.heightmapMax) +
                  " <= " + fmt(t.heightmapMin) + " m");
  if (hasHeightmap) t.heightmapPath = resolvePath(sourceName, heightmap);
  if (hasSurfaceFile) t.surfaceFilePath = resolvePath(sourceName, surfaceFile);
  if (t.surface == SurfaceKind::File) {
    if (!hasSurfaceFile)
      r.failKey("surface",
                "surface = \"file\" expects a 'surface_file' key in [terrain] naming an ESRI "
                "ASCII grid (.asc) or a PNG16 (.png with its .png.json sidecar)");
    try {
      loadSurfaceFile(t.surfaceFilePath, gridSpec(t));  // the file's grid must be the scene's
    } catch (const InputError& e) {
      r.failKey("surface_file", e.what());
    }
    return;
  }
  if (t.surface != SurfaceKind::Heightmap) return;
  if (!hasHeightmap)
    r.failKey("surface",
              "surface = \"heightmap\" expects a 'heightmap' key in [terrain] naming an 8- "
              "or 16-bit grey PNG");
  std::error_code ec;
  if (!fs::is_regular_file(t.heightmapPath, ec))
    r.failKey("heightmap", "file '" + t.heightmapPath +
                               "' not found (expected an 8- or 16-bit grey "
                               "PNG; relative paths are resolved against the scene file's folder)");
  try {
    probeHeightmapFile(t.heightmapPath);
  } catch (const InputError& e) {
    r.failKey("heightmap", e.what());
  }
}

void readMaterial(TableReader& r, soil::SoilMaterial& m) {
  r.number(soil::params::kLooseDensity, m.looseDensity);
  r.number(soil::params::kMaxDensity, m.maxDensity);
  r.number(soil::params::kYoungModulus, m.youngModulus);
  r.number(soil::params::kPoissonRatio, m.poissonRatio);
  r.number(soil::params::kFriction, m.frictionCoefficient);
  r.number(soil::params::kReposeAngle, m.reposeAngleDeg);
  r.finish();
  if (m.maxDensity < m.looseDensity)
    r.failKey(r.has("max_density") ? "max_density" : "loose_density",
              "expected max_density >= loose_density, got " + fmt(m.maxDensity) + " < " +
                  fmt(m.looseDensity) + " kg/m^3");
}

void readBekker(TableReader& r, soil::BekkerParams& b) {
  r.number(soil::params::kBekkerN, b.n);
  r.number(soil::params::kBekkerKc, b.kc);
  r.number(soil::params::kBekkerKphi, b.kphi);
  r.number(soil::params::kCohesion, b.cohesion);
  r.number(soil::params::kFrictionAngle, b.frictionAngleDeg);
  r.number(soil::params::kShearModulusK, b.shearModulusK);
  r.number(soil::params::kElasticStiffness, b.elasticStiffness);
  r.number(soil::params::kBekkerDamping, b.damping);
  r.finish();
}

void readExcavation(TableReader& r, soil::ExcavationSettings& e) {
  r.number(soil::params::kMarginCells, e.marginCells);
  r.number(soil::params::kToolFrictionAngle, e.toolFrictionAngleDeg);
  r.choice("passive_failure", e.passiveFailure,
           {{"planar", soil::PassiveFailure::Planar}, {"least", soil::PassiveFailure::Least}});
  r.number(soil::params::kPushSpeedEps, e.pushSpeedEps);
  r.number(soil::params::kCascadeReach, e.cascadeReachBladeHeights);
  r.finish();
}

// A material preset (tools/calibrate writes one): the grid parameters that one DEM material implies,
// the defaults that the scene's own keys override. Every key is required: a preset is one material.
void readMaterialPreset(const std::string& path, SceneConfig& sc) {
  toml::table root;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    throw InputError(path, sourceLine(e.source()), "malformed TOML: " + std::string(e.description()));
  }
  const Context ctx{path, nullptr};
  TableReader top(ctx, &root, "", 1);
  TableReader r = top.table("material_preset");
  top.finish();
  if (!top.has("material_preset"))
    top.fail(1, "expected a [material_preset] table (a soil material preset, as tools/calibrate writes)");
  static constexpr const char* kKeys[] = {
      "friction_angle_deg", "cohesion",      "repose_angle_deg", "grain_density",
      "solid_fraction",     "loose_density", "bank_density",     "tool_friction_angle_deg"};
  for (const char* key : kKeys)
    if (!r.has(key)) r.fail(r.line(), "[material_preset]: expected the key '" + std::string(key) + "'");
  double solidFraction = 0.0;  // 0 is refused below: a preset names its packing
  r.number(soil::params::kFrictionAngle, sc.soil.bekker.frictionAngleDeg);
  r.number(soil::params::kCohesion, sc.soil.bekker.cohesion);
  r.number(soil::params::kReposeAngle, sc.soil.material.reposeAngleDeg);
  r.number("grain_density", sc.particles.dem.particleDensity, positive("kg/m^3"));
  r.number(soil::params::kSolidFraction, solidFraction);
  r.number(soil::params::kLooseDensity, sc.soil.material.looseDensity);
  r.number("bank_density", sc.terrain.density, positive("kg/m^3"));
  r.number(soil::params::kToolFrictionAngle, sc.soil.excavation.toolFrictionAngleDeg);
  r.finish();
  sc.particles.hybrid.solidFraction = solidFraction;
  // One material: the grid's loose soil is the grains at the DEM's packing (to the 6 digits written).
  const double implied = sc.particles.dem.particleDensity * solidFraction;
  if (!(solidFraction > 0.0)) r.failKey("solid_fraction", "expected a solid fraction in (0, 0.7405], got 0");
  if (!(std::fabs(sc.soil.material.looseDensity - implied) <= 1e-5 * implied))
    r.failKey("loose_density", "expected grain_density x solid_fraction = " + fmt(implied) + " kg/m^3, got " +
                                   fmt(sc.soil.material.looseDensity));
}

void readSoil(TableReader& r, soil::SoilSettings& s) {
  r.number(soil::params::kAvalancheFraction, s.avalancheFraction);
  TableReader material = r.table("material");
  readMaterial(material, s.material);
  TableReader bekker = r.table("bekker");
  readBekker(bekker, s.bekker);
  TableReader excavation = r.table("excavation");
  readExcavation(excavation, s.excavation);
  r.finish();
  const std::string problem = soil::validate(s);
  if (!problem.empty()) r.fail(r.line(), "[soil]: " + problem);
}

void readBlock(TableReader& r, ParticleBlock& b) {
  b.line = r.line();
  soil::BlockRegion& g = b.region;
  r.choice("shape", g.shape,
           {{"box", soil::BlockRegion::Shape::Box}, {"cylinder", soil::BlockRegion::Shape::Cylinder}});
  r.vector3("lower", g.lower, finite("m"));
  r.vector3("upper", g.upper, finite("m"));
  r.vector3("base", g.base, finite("m"));
  r.number("radius", g.radius, positive("m"));
  r.number("height", g.height, positive("m"));
  r.choice("packing", b.packing,
           {{"hcp", ParticleBlock::Packing::Hcp},
            {"cubic", ParticleBlock::Packing::Cubic},
            {"random", ParticleBlock::Packing::Random}});
  r.number("jitter", b.jitter, interval(0.0, false, 1.0, true, "-"));
  int seed = 1;
  r.integer("seed", seed, 0, 2147483647, "-");
  b.seed = static_cast<std::uint64_t>(seed);
  r.finish();
  if (g.shape == soil::BlockRegion::Shape::Box && !(g.upper.array() > g.lower.array()).all())
    r.failKey(r.has("upper") ? "upper" : "lower", "expected every coordinate of 'upper' above 'lower'");
}

// A key whose absence means "inherit": out stays unset unless the table has it.
void optionalNumber(TableReader& r, const soil::Parameter& p, std::optional<double>& out) {
  double v = 0.0;
  const bool set = r.has(p.key);
  r.number(p, v);
  if (set) out = v;
}

void readWall(TableReader& r, soil::Wall& w) {
  r.choice("kind", w.kind,
           {{"plane", soil::WallKind::Plane},
            {"box", soil::WallKind::Box},
            {"cylinder", soil::WallKind::Cylinder}});
  r.vector3("center", w.center, finite("m"));
  Eigen::Vector3d direction = w.axis;
  r.vector3(w.kind == soil::WallKind::Plane ? "normal" : "axis", direction, finite("-"));
  const char* directionKey = w.kind == soil::WallKind::Plane ? "normal" : "axis";
  if (!(direction.norm() > 0.0)) r.failKey(directionKey, "expected a non-zero direction");
  w.axis = direction.normalized();
  Eigen::Vector3d size = 2.0 * w.halfExtents;
  r.vector3("size", size, positive("m"));
  w.halfExtents = 0.5 * size;
  r.number("radius", w.radius, positive("m"));
  double height = 2.0 * w.halfHeight;
  r.number("height", height, positive("m"));
  w.halfHeight = 0.5 * height;
  r.flag("contains", w.containsParticles);
  r.number("remove_at", w.removeTime, nonNegative("s"));
  // The wall's own material (docs/dem.md): same keys and ranges as the particles'.
  optionalNumber(r, soil::params::kContactFriction, w.friction);
  optionalNumber(r, soil::params::kRollingResistance, w.rollingResistance);
  optionalNumber(r, soil::params::kParticleYoungModulus, w.youngModulus);
  optionalNumber(r, soil::params::kParticlePoissonRatio, w.poissonRatio);
  r.finish();
}

// The axis-aligned bounds of a block region (cylinders stand along +z).
void regionBounds(const soil::BlockRegion& g, Eigen::Vector3d& lo, Eigen::Vector3d& hi) {
  if (g.shape == soil::BlockRegion::Shape::Box) {
    lo = g.lower;
    hi = g.upper;
  } else {
    lo = g.base - Eigen::Vector3d(g.radius, g.radius, 0.0);
    hi = g.base + Eigen::Vector3d(g.radius, g.radius, g.height);
  }
}

bool boundsOverlap(const soil::BlockRegion& a, const soil::BlockRegion& b) {
  Eigen::Vector3d alo, ahi, blo, bhi;
  regionBounds(a, alo, ahi);
  regionBounds(b, blo, bhi);
  return (alo.array() < bhi.array()).all() && (blo.array() < ahi.array()).all();
}

// [particles] restitution, kept apart from the other keys: it is mapped onto the damping and the
// substeps once the step is final (applyRestitution below). It replaces the damping key.
void readRestitution(TableReader& r, ParticleSettings& p) {
  optionalNumber(r, soil::params::kRestitution, p.restitution);
  p.restitutionLine = r.lineOf(soil::params::kRestitution.key);
  if (p.restitution && r.has(soil::params::kSpookDamping.key))
    r.failKey(soil::params::kRestitution.key,
              "expected either 'restitution' or 'damping', not both (restitution sets the damping)");
}

// Sets the damping and the DEM substeps that give the scene's restitution at its step, particle
// radius, density and materials; bad input when out of reach (the message gives the range).
void applyRestitution(SceneConfig& sc) {
  ParticleSettings& p = sc.particles;
  if (!p.restitution) return;
  const double r = p.hybrid.particleRadius > 0.0 ? p.hybrid.particleRadius : 0.5 * sc.terrain.cellSize;
  const soil::RestitutionMap map = soil::mapRestitution(*p.restitution, p.dem, r, sc.sim.step);
  if (!map.problem.empty())
    throw InputError(sc.sourcePath, p.restitutionLine,
                     "'restitution' in [particles]: " + map.problem + ", got " + fmt(*p.restitution));
  p.dem.damping = map.damping;
  p.dem.substeps = map.substeps;
}

// soil: the scene's soil material, which the spheres are made of unless the table says otherwise.
void readParticles(TableReader& r, const soil::SoilMaterial& soil, const std::string& sourceName,
                   ParticleSettings& p) {
  soil::DemSettings& d = p.dem;
  soil::HybridSettings& h = p.hybrid;
  d.particle.youngModulus = soil.youngModulus;
  d.particle.poissonRatio = soil.poissonRatio;
  d.friction = soil.frictionCoefficient;
  r.number(soil::params::kParticleRadius, h.particleRadius);
  r.number(soil::params::kParticleDensity, d.particleDensity);
  r.number(soil::params::kParticleYoungModulus, d.particle.youngModulus);
  r.number(soil::params::kParticlePoissonRatio, d.particle.poissonRatio);
  r.number(soil::params::kBoundaryYoungModulus, d.boundary.youngModulus);
  r.number(soil::params::kBoundaryPoissonRatio, d.boundary.poissonRatio);
  r.number(soil::params::kContactFriction, d.friction);
  r.number(soil::params::kRollingResistance, d.rollingResistance);
  r.number(soil::params::kSpookDamping, d.damping);
  readRestitution(r, p);
  r.integer(soil::params::kIterations, d.iterations);
  r.number(soil::params::kResidualTolerance, d.residualTolerance);
  r.flag("warm_start", d.warmStart);
  r.choice("sweep_order", d.sweepOrder,
           {{"alternating", soil::DemSweepOrder::Alternating},
            {"ascending", soil::DemSweepOrder::Ascending},
            {"descending", soil::DemSweepOrder::Descending}});
  r.flag("twisting_friction", d.twistingFriction);
  r.number(soil::params::kSkin, d.skin);
  r.integer(soil::params::kParticleCap, h.particleCap);
  r.number(soil::params::kBudgetMs, h.budgetMs);
  r.number(soil::params::kBudgetParticleUs, h.budgetParticleUs);
  r.number(soil::params::kBudgetContactSweepUs, h.budgetContactSweepUs);
  r.number(soil::params::kSolidFraction, h.solidFraction);
  r.number(soil::params::kSettleSpeed, h.settleSpeed);
  r.number(soil::params::kSettleTime, h.settleTime);
  r.number(soil::params::kToolMargin, h.toolMargin);
  std::vector<TableReader> blocks = r.tables("block");
  for (TableReader& b : blocks) {
    p.blocks.emplace_back();
    readBlock(b, p.blocks.back());
  }
  // Blocks must not overlap: their spheres would start inside each other (a hundred coincident
  // blocks blow up at the first contact). Checked on the regions' bounding boxes.
  for (std::size_t a = 0; a < p.blocks.size(); ++a)
    for (std::size_t b = 0; b < a; ++b)
      if (boundsOverlap(p.blocks[a].region, p.blocks[b].region))
        blocks[a].fail(p.blocks[a].line, "[[particles.block]]: the region overlaps the block at line " +
                                             std::to_string(p.blocks[b].line) +
                                             "; expected blocks whose regions do not overlap");
  for (TableReader& f : r.tables("file")) {
    ParticleFile file;
    file.line = f.line();
    std::string path;
    if (!f.text("path", path) || path.empty())
      f.fail(f.line(), "[[particles.file]]: expected a 'path' to a .csv (x,y,z,r) or legacy .vtk file");
    f.vector3("offset", file.offset, finite("m"));
    f.finish();
    file.path = resolvePath(sourceName, path);
    const SphereBed bed = readSphereBed(file.path);
    if (bed.centres.empty()) f.failKey("path", "the file '" + file.path + "' holds no sphere");
    for (const Eigen::Vector3d& c : bed.centres) file.centres.push_back(c + file.offset);
    file.radii = bed.radii;
    p.files.push_back(std::move(file));
  }
  std::vector<TableReader> walls = r.tables("wall");
  for (TableReader& w : walls) {
    p.walls.emplace_back();
    readWall(w, p.walls.back());
  }
  r.finish();
  std::string problem = soil::validate(d);
  if (problem.empty()) problem = soil::validate(h);
  if (!problem.empty()) r.fail(r.line(), "[particles]: " + problem);
}

void readVehicle(TableReader& r, std::optional<vehicle::DozerSettings>& dozer) {
  bool enabled = true;
  vehicle::DozerSettings d;
  r.flag("enabled", enabled);
  r.number(vehicle::params::kChassisMass, d.chassisMass);
  r.number(vehicle::params::kTrackMass, d.trackMass);
  r.number(vehicle::params::kBladeMass, d.bladeMass);
  Eigen::Vector3d chassisSize = 2.0 * d.chassisHalfExtents;
  r.vector3("chassis_size", chassisSize, positive("m"));
  d.chassisHalfExtents = 0.5 * chassisSize;
  r.number(vehicle::params::kChassisHeight, d.chassisHeight);
  r.number(vehicle::params::kComForwardOffset, d.comForwardOffset);
  r.number(vehicle::params::kTrackLength, d.trackLength);
  r.number(vehicle::params::kTrackWidth, d.trackWidth);
  r.number(vehicle::params::kTrackHeight, d.trackHeight);
  r.number(vehicle::params::kTrackGauge, d.trackGauge);
  r.number(vehicle::params::kBladeWidth, d.bladeWidth);
  r.number(vehicle::params::kBladeHeight, d.bladeHeight);
  r.number(vehicle::params::kBladeThickness, d.bladeThickness);
  r.number(vehicle::params::kBladeForwardOffset, d.bladeForwardOffset);
  r.number(vehicle::params::kArmPivotForwardOffset, d.armPivotForwardOffset);
  r.number(vehicle::params::kArmPivotHeight, d.armPivotHeight);
  r.number(vehicle::params::kBladeMinHeight, d.bladeMinHeight);
  r.number(vehicle::params::kBladeMaxHeight, d.bladeMaxHeight);
  r.number(vehicle::params::kBladeLiftSpeed, d.bladeLiftSpeed);
  r.number(vehicle::params::kBladeLiftAccel, d.bladeLiftAccel);
  r.number(vehicle::params::kBladeLiftMaxTorque, d.bladeLiftMaxTorque);
  r.number(vehicle::params::kMaxBeltSpeed, d.maxBeltSpeed);
  r.number(vehicle::params::kMaxReverseSpeed, d.maxReverseSpeed);
  r.number(vehicle::params::kEnginePower, d.enginePower);
  r.number(vehicle::params::kMaxTractiveForce, d.maxTractiveForce);
  r.number(vehicle::params::kBeltInertiaMass, d.beltInertiaMass);
  r.number(vehicle::params::kThrottleRate, d.throttleRate);
  r.number(vehicle::params::kSteerRate, d.steerRate);
  r.number(vehicle::params::kSteerRatio, d.steerRatio);
  r.vector3("position", d.startPosition, finite("m"), true);
  r.number(vehicle::params::kStartHeading, d.startHeadingDeg);
  r.finish();
  if (d.trackGauge <= d.trackWidth)
    r.failKey(r.has("track_gauge") ? "track_gauge" : "track_width",
              "expected track_gauge > track_width (the tracks may not overlap), got " + fmt(d.trackGauge) +
                  " <= " + fmt(d.trackWidth) + " m");
  if (d.bladeMinHeight >= d.bladeMaxHeight)
    r.failKey(r.has("blade_max_height") ? "blade_max_height" : "blade_min_height",
              "expected blade_min_height < blade_max_height, got " + fmt(d.bladeMinHeight) +
                  " >= " + fmt(d.bladeMaxHeight) + " m");
  if (std::fabs(d.comForwardOffset) > 0.5 * d.trackLength)
    r.failKey("com_forward_offset", "expected the centre of mass within half the track length (" +
                                        fmt(0.5 * d.trackLength) + " m) of the tracks' centre, got " +
                                        fmt(d.comForwardOffset) + " m");
  const std::string problem = vehicle::validate(d);
  if (!problem.empty()) r.fail(r.line(), "[vehicle]: " + problem);
  if (enabled)
    dozer = d;
  else
    dozer.reset();
}

/// Empty when the dozer's plan-view footprint (tracks, chassis, blade) lies on the terrain, else why not.
std::string footprintProblem(const vehicle::DozerSettings& d, const TerrainSettings& t) {
  const soil::GridSpec spec = gridSpec(t);
  const double xMax = spec.x0 + spec.nx * spec.dx;
  const double yMax = spec.y0 + spec.ny * spec.dx;
  const double rear = std::max(0.5 * d.trackLength, d.chassisHalfExtents.x());
  const double front = std::max(rear, d.bladeForwardOffset + 0.5 * d.bladeThickness);
  const double half =
      std::max({0.5 * (d.trackGauge + d.trackWidth), d.chassisHalfExtents.y(), 0.5 * d.bladeWidth});
  const double c = std::cos(soil::degToRad(d.startHeadingDeg));
  const double s = std::sin(soil::degToRad(d.startHeadingDeg));
  const double corners[4][2] = {{front, half}, {front, -half}, {-rear, half}, {-rear, -half}};
  for (const auto& k : corners) {
    const double x = d.startPosition.x() + c * k[0] - s * k[1];
    const double y = d.startPosition.y() + s * k[0] + c * k[1];
    if (x >= spec.x0 && x <= xMax && y >= spec.y0 && y <= yMax) continue;
    return "the dozer at (" + fmt(d.startPosition.x()) + ", " + fmt(d.startPosition.y()) + ") m, heading " +
           fmt(d.startHeadingDeg) + " deg, reaches (" + fmt(x) + ", " + fmt(y) +
           ") m, outside the terrain (x in [" + fmt(spec.x0) + ", " + fmt(xMax) + "], y in [" + fmt(spec.y0) +
           ", " + fmt(yMax) + "] m); expected its tracks, chassis and blade on the terrain";
  }
  return {};
}

// [[tools]]: kinematic tools of a soil bin, each boxes on a keyframed path.
void readTools(std::vector<TableReader>& readers, std::vector<SceneTool>& tools) {
  for (TableReader& r : readers) {
    SceneTool t;
    t.line = r.line();
    if (!r.text("name", t.name))
      r.fail(r.line(),
             "[[tools]]: expected a 'name' (letters, digits and '_'; it names the metrics columns)");
    const bool wordy = !t.name.empty() && std::all_of(t.name.begin(), t.name.end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
    });
    if (!wordy) r.failKey("name", "expected letters, digits and '_' only, got \"" + t.name + "\"");
    for (const SceneTool& other : tools)
      if (other.name == t.name)
        r.failKey("name", "expected a name no other tool has, \"" + t.name + "\" is the tool's at line " +
                              std::to_string(other.line));
    r.flag("cuts", t.cuts);
    r.number("heading_deg", t.headingDeg, interval(-360.0, false, 360.0, false, "deg"));
    for (TableReader& b : r.tables("box")) {
      SceneToolBox box;
      box.line = b.line();
      if (!b.has("size")) b.fail(b.line(), "[[tools.box]]: expected a 'size' [x, y, z] (m)");
      b.vector3("center", box.center, finite("m"));
      b.vector3("size", box.size, positive("m"));
      b.number("pitch_deg", box.pitchDeg, interval(-90.0, false, 90.0, false, "deg"));
      b.finish();
      t.boxes.push_back(box);
    }
    if (t.boxes.empty()) r.fail(r.line(), "[[tools]] '" + t.name + "': expected at least one [[tools.box]]");
    for (TableReader& k : r.tables("keyframe")) {
      ToolKeyframe f;
      if (!k.has("t") || !k.has("position"))
        k.fail(k.line(), "[[tools.keyframe]]: expected 't' (s) and 'position' [x, y, z] (m)");
      k.number("t", f.time, nonNegative("s"));
      k.vector3("position", f.position, finite("m"));
      k.number("pitch_deg", f.pitchDeg, interval(-90.0, false, 90.0, false, "deg"));
      k.finish();
      if (!t.keyframes.empty() && !(f.time > t.keyframes.back().time))
        k.failKey("t", "expected keyframe times increasing, got " + fmt(f.time) + " s after " +
                           fmt(t.keyframes.back().time) + " s");
      t.keyframes.push_back(f);
    }
    if (t.keyframes.empty())
      r.fail(r.line(), "[[tools]] '" + t.name + "': expected at least one [[tools.keyframe]]");
    r.finish();
    tools.push_back(std::move(t));
  }
}

void readCamera(TableReader& r, CameraSettings& c) {
  r.choice("mode", c.mode,
           {{"follow", CameraMode::Follow},
            {"side", CameraMode::Side},
            {"blade", CameraMode::Blade},
            {"top", CameraMode::Top},
            {"fixed", CameraMode::Fixed}});
  r.vector3("position", c.position, finite("m"));
  r.vector3("target", c.target, finite("m"));
  r.number("follow_distance", c.followDistance, positive("m"));
  r.number("follow_height", c.followHeight, finite("m"));
  r.number("fov_deg", c.fovDeg, interval(0.0, true, 180.0, true, "deg"));
  r.finish();
  if (c.mode == CameraMode::Fixed && c.position == c.target)
    r.failKey(r.has("target") ? "target" : "position",
              "expected the fixed camera's position and target to differ");
}

void readOutput(TableReader& r, OutputSettings& o) {
  r.integer("width", o.width, 16, 8192, "px");
  r.integer("height", o.height, 16, 8192, "px");
  r.number("fps", o.fps, positive("frames per simulated second"));
  r.finish();
}

SceneConfig readScene(const toml::table& root, const std::string& sourceName,
                      std::vector<std::string>* keyLog) {
  const Context ctx{sourceName, keyLog};
  SceneConfig sc;
  sc.sourcePath = sourceName;
  TableReader top(ctx, &root, "", 1);
  top.text("name", sc.name);
  std::string replay;
  const bool hasReplay = top.text("replay", replay);
  TableReader simulation = top.table("simulation");
  readSimulation(simulation, sc.sim);
  // The preset's knobs are the defaults that the tables' own keys override, in any order.
  const PresetKnobs knobs = presetKnobs(sc.sim.preset);
  sc.terrain.cellSize = knobs.cellSize;
  sc.particles.dem.iterations = knobs.iterations;
  sc.particles.hybrid.particleRadius = knobs.particleRadius;
  TableReader soilReader = top.table("soil");
  std::string preset;
  if (soilReader.text("material_preset", preset)) {
    const std::string path = resolvePath(sourceName, preset);
    std::error_code ec;
    if (!fs::is_regular_file(path, ec))
      soilReader.failKey("material_preset",
                         "file '" + path +
                             "' not found (expected a material preset TOML file, as tools/calibrate writes; "
                             "relative paths are resolved against the scene file's folder)");
    readMaterialPreset(path, sc);
  }
  TableReader terrain = top.table("terrain");
  readTerrain(terrain, sc.terrain, sourceName);
  readSoil(soilReader, sc.soil);
  TableReader vehicleReader = top.table("vehicle");
  readVehicle(vehicleReader, sc.dozer);
  TableReader particles = top.table("particles");
  readParticles(particles, sc.soil.material, sourceName, sc.particles);
  std::vector<TableReader> toolReaders = top.tables("tools");
  readTools(toolReaders, sc.tools);
  TableReader camera = top.table("camera");
  readCamera(camera, sc.camera);
  TableReader output = top.table("output");
  readOutput(output, sc.output);
  top.finish();
  sc.sceneKnobs = {simulation.has("step"), simulation.has("max_vehicle_substep"), particles.has("iterations"),
                   particles.has("radius"), terrain.has("cell_size")};

  if (sc.terrain.density > sc.soil.material.maxDensity)
    terrain.failKey("density", "expected the initial density at most soil.material.max_density (" +
                                   fmt(sc.soil.material.maxDensity) + " kg/m^3), got " +
                                   fmt(sc.terrain.density) + " kg/m^3");
  if (sc.dozer) {
    const std::string problem = footprintProblem(*sc.dozer, sc.terrain);
    if (!problem.empty()) vehicleReader.failKey("position", problem);
  }
  if (const std::string problem = particleRadiusProblem(sc); !problem.empty())
    particles.has("radius") ? particles.failKey("radius", problem) : terrain.failKey("cell_size", problem);
  if (hasReplay) {
    if (replay.empty()) top.failKey("replay", "expected a path to a .keys replay file, got \"\"");
    sc.replayPath = resolvePath(sourceName, replay);
    std::error_code ec;
    if (sc.replayPath != kBuiltinPushReplayPath && !fs::is_regular_file(sc.replayPath, ec))
      top.failKey("replay", "file '" + sc.replayPath +
                                "' not found (expected a .keys replay file; "
                                "relative paths are resolved against the scene file's folder)");
  }
  applyRestitution(sc);
  return sc;
}

}  // namespace

namespace {

// One --set KEY=VALUE into the parsed scene: KEY dotted from the top ("simulation.step"), VALUE a
// TOML value, or a string when it is not one (--set simulation.fidelity=balanced).
void applySetting(toml::table& root, const std::string& setting) {
  const std::size_t eq = setting.find('=');
  const std::string key = setting.substr(0, eq);
  if (eq == std::string::npos || key.empty() || key.front() == '.' || key.back() == '.' ||
      key.find("..") != std::string::npos)
    throw InputError("--set", 0,
                     "'" + setting + "'; expected KEY=VALUE with a dotted scene key (simulation.step=0.01)");
  toml::table* table = &root;
  std::size_t start = 0;
  for (std::size_t dot = key.find('.'); dot != std::string::npos;
       start = dot + 1, dot = key.find('.', start)) {
    const std::string part = key.substr(start, dot - start);
    toml::node* node = table->get(part);
    if (!node) node = &table->insert_or_assign(part, toml::table{}).first->second;
    if (!node->is_table())
      throw InputError("--set", 0, "'" + key + "': " + key.substr(0, dot) + " is not a table of the scene");
    table = node->as_table();
  }
  const std::string leaf = key.substr(start);
  const std::string text = setting.substr(eq + 1);
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + text, "--set " + key);
  } catch (const toml::parse_error&) {
    table->insert_or_assign(leaf, text);
    return;
  }
  // A scalar goes in as a fresh value, without the source line of the one-line document it was
  // parsed from, so that an error about it names no line of the scene file.
  parsed.get("v")->visit([&](auto&& node) {
    using Node = std::decay_t<decltype(node)>;
    if constexpr (std::is_same_v<Node, toml::table> || std::is_same_v<Node, toml::array>)
      table->insert_or_assign(leaf, std::move(node));
    else
      table->insert_or_assign(leaf, node.get());
  });
}

}  // namespace

SceneConfig parseScene(const std::string& tomlText, const std::string& sourceName,
                       const std::vector<std::string>& settings) {
  toml::table root;
  try {
    root = toml::parse(tomlText, sourceName);
  } catch (const toml::parse_error& e) {
    throw InputError(sourceName, sourceLine(e.source()), "malformed TOML: " + std::string(e.description()));
  }
  for (const std::string& setting : settings) applySetting(root, setting);
  return readScene(root, sourceName, nullptr);
}

SceneConfig loadScene(const std::string& path, const std::vector<std::string>& settings) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw InputError(path, 0, "is a folder; expected a scene TOML file");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot open the scene file (expected a scene TOML file)");
  std::ostringstream text;
  text << f.rdbuf();
  return parseScene(text.str(), path, settings);
}

PresetKnobs presetKnobs(Preset p) {
  // Chosen from tools/tradeoff's sweep (docs/accuracy.md). grid and balanced are the knobs the
  // scenes had before the presets, so that "grid" and "hybrid" scenes run as they did.
  switch (p) {
    case Preset::Grid:
      return {Fidelity::Grid, 1.0 / 60.0, 1.0 / 240.0, 10, 0.0, 0.1};
    case Preset::Fast:
      return {Fidelity::Hybrid, 1.0 / 60.0, 1.0 / 120.0, 5, 0.0, 0.2};
    case Preset::Balanced:
      return {Fidelity::Hybrid, 1.0 / 60.0, 1.0 / 240.0, 10, 0.0, 0.1};
    case Preset::Accurate:
      return {Fidelity::Hybrid, 1.0 / 120.0, 1.0 / 480.0, 20, 0.0, 0.1};
  }
  return presetKnobs(Preset::Grid);
}

const char* presetName(Preset p) {
  switch (p) {
    case Preset::Grid:
      return "grid";
    case Preset::Fast:
      return "fast";
    case Preset::Balanced:
      return "balanced";
    case Preset::Accurate:
      return "accurate";
  }
  return "grid";
}

std::optional<Preset> presetNamed(const std::string& word) {
  for (Preset p : {Preset::Grid, Preset::Fast, Preset::Balanced, Preset::Accurate})
    if (word == presetName(p)) return p;
  if (word == "hybrid") return Preset::Balanced;
  return std::nullopt;
}

void applyPreset(SceneConfig& sc, Preset p, const std::string& source) {
  const PresetKnobs k = presetKnobs(p);
  const SceneKnobs& own = sc.sceneKnobs;
  sc.sim.preset = p;
  sc.sim.fidelity = k.fidelity;
  if (!own.step) sc.sim.step = k.step;
  if (!own.maxVehicleSubstep) sc.sim.maxVehicleSubstep = k.maxVehicleSubstep;
  if (!own.iterations) sc.particles.dem.iterations = k.iterations;
  if (!own.particleRadius) sc.particles.hybrid.particleRadius = k.particleRadius;
  if (!own.cellSize) sc.terrain.cellSize = k.cellSize;
  std::string problem = gridSizeProblem(sc.terrain);
  if (problem.empty() && sc.dozer) problem = footprintProblem(*sc.dozer, sc.terrain);
  if (problem.empty()) problem = particleRadiusProblem(sc);
  if (!problem.empty())
    throw InputError(source, 0, std::string("preset '") + presetName(p) + "': " + problem);
  applyRestitution(sc);  // the step may have changed
}

const char* defaultSceneText() { return embedded::kDefaultScene; }

SceneConfig defaultScene(const std::vector<std::string>& settings) {
  return parseScene(embedded::kDefaultScene, kBuiltinSceneName, settings);
}

std::vector<std::string> sceneKeys() {
  std::vector<std::string> keys;
  readScene(toml::table{}, "<keys>", &keys);
  return keys;
}

}  // namespace soilbox
