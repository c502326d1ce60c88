// The modules' fronts: outside soil/ only soil/SoilWorld.h is included from it, outside vehicle/
// only vehicle/Dozer.h, and tools take src/ through src/Soilbox.h; soil/ sees neither vehicle/
// nor src/, vehicle/ does not see src/. The rest of each module is its own (its detail/ folder).
// Tests may include internals, and so may benchmarks and probes of the soil module's insides.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

struct Include {
  std::string file;
  int line = 0;
  std::string path;
};

// Every `#include "..."` in the C++ files below `dir` (relative to the source tree).
std::vector<Include> includesUnder(const std::string& dir) {
  std::vector<Include> out;
  const fs::path root = fs::path(SOILBOX_SOURCE_DIR) / dir;
  const std::regex include(R"re(^\s*#\s*include\s+"([^"]+)")re");
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    const std::string ext = e.path().extension().string();
    if (!e.is_regular_file() || (ext != ".h" && ext != ".cpp")) continue;
    std::ifstream f(e.path());
    int n = 0;
    for (std::string line; std::getline(f, line);) {
      ++n;
      std::smatch m;
      if (std::regex_search(line, m, include))
        out.push_back({fs::relative(e.path(), SOILBOX_SOURCE_DIR).string(), n, m[1]});
    }
  }
  return out;
}

bool startsWith(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

}  // namespace

TEST(Layering, OutsideAModuleOnlyItsFrontIsIncluded) {
  int seen = 0;
  for (const char* dir : {"src", "vehicle"}) {
    for (const Include& inc : includesUnder(dir)) {
      if (startsWith(inc.path, "soil/")) {
        ++seen;
        EXPECT_EQ(inc.path, "soil/SoilWorld.h") << inc.file << ":" << inc.line;
      }
      if (startsWith(inc.path, "vehicle/") && !startsWith(inc.file, "vehicle/")) {
        ++seen;
        EXPECT_EQ(inc.path, "vehicle/Dozer.h") << inc.file << ":" << inc.line;
      }
    }
  }
  EXPECT_GT(seen, 0) << "the scan found no include of either module";
}

// Programs built on the library (tools/, examples/, the Python module) take src/ through its
// public header.
TEST(Layering, ToolsUseTheApplicationsPublicHeader) {
  for (const char* dir : {"tools", "examples", "python"}) {
    int seen = 0;
    for (const Include& inc : includesUnder(dir))
      if (startsWith(inc.path, "src/")) {
        ++seen;
        EXPECT_EQ(inc.path, "src/Soilbox.h") << inc.file << ":" << inc.line;
      }
    EXPECT_GT(seen, 0) << "nothing in " << dir << "/ includes src/";
  }
}

TEST(Layering, LowerModulesDoNotSeeHigherOnes) {
  for (const Include& inc : includesUnder("soil"))
    EXPECT_TRUE(startsWith(inc.path, "soil/")) << inc.file << ":" << inc.line << " includes " << inc.path;
  for (const Include& inc : includesUnder("vehicle"))
    EXPECT_FALSE(startsWith(inc.path, "src/")) << inc.file << ":" << inc.line << " includes " << inc.path;
}
