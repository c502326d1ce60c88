#pragma once
// Output files: the per-step metrics CSV, the summary JSON and the final terrain as an ESRI ASCII
// grid. Numbers are printed with enough digits to round-trip, so equal states give equal files.
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "soil/SoilWorld.h"
#include "src/Scene.h"

namespace soilbox {

class Simulation;

/// One CSV row per step; the header names every column with its unit.
class MetricsWriter {
 public:
  /// The scene's tools add their force, torque and travel columns, tool_<name>_fx_n and so on.
  /// Throws InputError if the file cannot be created.
  MetricsWriter(const std::string& path, const std::vector<SceneTool>& tools);
  ~MetricsWriter();
  MetricsWriter(const MetricsWriter&) = delete;
  MetricsWriter& operator=(const MetricsWriter&) = delete;
  void write(const Simulation& sim);
  void flush();

 private:
  std::FILE* file_ = nullptr;
};

/// The summary of a run (see docs/outputs.md for every key).
nlohmann::json makeSummary(const Simulation& sim, double wallSeconds, const std::string& replay);

/// Writes text to path through a temporary file and a rename, so a reader never sees half a file.
void writeTextFile(const std::string& path, const std::string& text);

/// The particles (position, radius, velocity, speed) as a legacy VTK POLYDATA file of vertices,
/// which ParaView opens (show it with a Glyph filter scaled by "radius").
std::string particlesVtk(const soil::DemState& particles, double time);

/// The height grid as an ESRI ASCII raster (first row is the northernmost, +y).
std::string esriAsciiGrid(const soil::HeightGrid& grid);

}  // namespace soilbox
