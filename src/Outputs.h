#pragma once
// Output files: the per-step metrics CSV, the summary JSON and the final terrain as an ESRI ASCII
// grid. Numbers are printed with enough digits to round-trip, so equal states give equal files.
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "soil/SoilWorld.h"
#include "src/OutputFile.h"
#include "src/Scene.h"

namespace soilbox {

class Simulation;

/// The metrics columns of a scene with these tools, in the CSV's order (docs/outputs.md).
std::vector<std::string> metricNames(const std::vector<SceneTool>& tools);
/// The last step's metrics, one value per metricNames(sim.scene().tools) column.
std::vector<double> metricValues(const Simulation& sim);

/// One CSV row per step; the header names every column with its unit. Written through an
/// OutputFile: the file appears whole at commit(), or not at all.
class MetricsWriter {
 public:
  /// The scene's tools add their force, torque and travel columns, tool_<name>_fx_n and so on.
  /// Throws InputError if the file cannot be created.
  MetricsWriter(const std::string& path, const std::vector<SceneTool>& tools);
  void write(const Simulation& sim);  // throws OutputError
  /// Makes the rows written so far the file (throws OutputError). Without it nothing appears.
  void commit() { file_.commit(); }

 private:
  OutputFile file_;
};

/// The summary of a run (see docs/outputs.md for every key).
nlohmann::json makeSummary(const Simulation& sim, double wallSeconds, const std::string& replay);

/// Writes text to path through a temporary file and a rename, so a reader never sees half a file
/// (an OutputFile). Throws OutputError naming the file when it cannot be written.
void writeTextFile(const std::string& path, const std::string& text);

/// The particles (position, radius, velocity, speed) as a legacy VTK POLYDATA file of vertices,
/// which ParaView opens (show it with a Glyph filter scaled by "radius").
std::string particlesVtk(const soil::DemState& particles, double time);

/// The height grid as an ESRI ASCII raster (first row is the northernmost, +y).
std::string esriAsciiGrid(const soil::HeightGrid& grid);

}  // namespace soilbox
