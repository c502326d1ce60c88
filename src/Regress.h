#pragma once
// The regression runner: `soilbox regress CASES.toml`. Each case names a scene, a replay, a
// duration and a fidelity, and pins the final terrain volume (and, optionally, the spoil's volume
// and centroid) with a relative tolerance. See docs/regression.md for the file format.
#include <iosfwd>
#include <string>
#include <vector>

namespace soilbox {

/// A golden value and where it stands in the cases file (for --update).
struct RegressPin {
  bool present = false;
  double expected = 0.0;
  int line = 0;    ///< line of its key in the cases file
  int column = 0;  ///< column (1-based) where its value starts
};

struct RegressCase {
  std::string name;
  std::string scene;            ///< path resolved against the cases file; "default" = built-in
  std::string replay;           ///< path resolved against the cases file; empty = the scene's
  double duration = -1.0;       ///< s; < 0: the scene's own
  std::string fidelity;         ///< empty: the scene's own
  double expectedVolume = 0.0;  ///< m^3
  double relTolerance = 1e-9;   ///< -
  int expectedLine = 0;         ///< line of expected_volume_m3 in the cases file (for --update)
  int expectedColumn = 0;       ///< column (1-based) where its value starts (for --update)
  RegressPin spoilVolume;       ///< expected_spoil_m3: Simulation::spoil()'s volume, m^3
  RegressPin spoilX;            ///< expected_spoil_x_m: its centroid's x, m
};

/// Parses a cases file. Throws InputError.
std::vector<RegressCase> loadRegressCases(const std::string& path);
/// The same from the file's text (path names it in messages and resolves relative paths).
std::vector<RegressCase> parseRegressCases(const std::string& text, const std::string& path);

struct RegressOptions {
  bool update = false;    ///< rewrite the golden values (expected_*) with what the runs gave
  std::string junitPath;  ///< empty: no JUnit XML
};

/// Runs every case, prints a table to out, returns the exit code (0 all pass, 4 some failed).
int runRegress(const std::string& casesPath, const RegressOptions& options, std::ostream& out);

}  // namespace soilbox
