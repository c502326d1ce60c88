#pragma once
// Helpers shared by the test files: a scratch folder unique to the running test, the soilbox
// command line run as a child process, small file readers and writers, and the flat grid most
// soil tests start from.
//
// Every file a test writes goes under its own ScratchDir: $TMPDIR/soilbox_<suite>_<test>_XXXXXX,
// made by mkdtemp, so that tests run in parallel (ctest -j, --schedule-random) or two checkouts
// testing at once never share or delete each other's files.
#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/wait.h>

#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "soil/detail/HeightGrid.h"

namespace soilbox::test {

namespace fs = std::filesystem;

/// A fresh folder for the running test, removed with everything in it when this goes out of
/// scope (kept when SOILBOX_KEEP_TEST_FILES is set in the environment, to look at after a failure).
class ScratchDir {
 public:
  /// tag tells apart several folders of one test; empty is fine.
  explicit ScratchDir(const std::string& tag = "") {
    std::string name = "soilbox";
    if (const auto* info = ::testing::UnitTest::GetInstance()->current_test_info())
      name += std::string("_") + info->test_suite_name() + "_" + info->name();
    if (!tag.empty()) name += "_" + tag;
    for (char& c : name)
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-') c = '_';
    std::string pattern = (fs::temp_directory_path() / (name + "_XXXXXX")).string();
    if (!::mkdtemp(pattern.data())) throw std::runtime_error("mkdtemp failed for " + pattern);
    path_ = pattern;
  }
  ~ScratchDir() {
    if (std::getenv("SOILBOX_KEEP_TEST_FILES")) return;
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;

  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& name) const { return path_ / name; }
  std::string str() const { return path_.string(); }

 private:
  fs::path path_;
};

/// The exit status of a finished child: its exit code, or -1 when it did not exit normally
/// (killed by a signal).
inline int exitCode(int status) { return WIFEXITED(status) ? WEXITSTATUS(status) : -1; }

/// Runs `soilbox args` with stdout and stderr discarded and returns its exit code (-1 if it did
/// not exit normally). envPrefix goes before the binary (for example "env -u LP_NUM_THREADS").
inline int runCli(const std::string& args, const std::string& envPrefix = "") {
  const std::string cmd =
      envPrefix + (envPrefix.empty() ? "" : " ") + "'" + SOILBOX_BINARY + "' " + args + " >/dev/null 2>&1";
  return exitCode(std::system(cmd.c_str()));
}

inline std::string readText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

inline std::vector<char> readBytes(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::vector<char>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

inline void writeText(const fs::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary);
  f << text;
}

/// A finished command line run: exit code (-1: killed by a signal), stdout and stderr.
struct CliRun {
  int code = -1;
  std::string out, err;
};

/// Runs `soilbox args` and captures its stdout and stderr through files in dir.
inline CliRun runCliCaptured(const std::string& args, const fs::path& dir) {
  const fs::path out = dir / "cli.stdout", err = dir / "cli.stderr";
  const std::string cmd =
      std::string("'") + SOILBOX_BINARY + "' " + args + " >'" + out.string() + "' 2>'" + err.string() + "'";
  CliRun r;
  r.code = exitCode(std::system(cmd.c_str()));
  r.out = readText(out);
  r.err = readText(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

inline nlohmann::json readJson(const fs::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

/// A summary minus what depends on the wall clock.
inline nlohmann::json physicsOnly(nlohmann::json j) {
  j.erase("wall_time_s");
  j.erase("real_time_factor");
  j.erase("timing");
  return j;
}

/// A flat nx x ny grid of cell size dx (m) with its corner at the origin: surface z and bedrock
/// bed (m) everywhere, soil of density rho (kg/m^3).
inline soil::HeightGrid flatGrid(int nx, int ny, double z, double bed, double rho, double dx = 0.1) {
  const soil::GridSpec s{nx, ny, dx, 0.0, 0.0};
  const std::size_t n = static_cast<std::size_t>(nx) * ny;
  return soil::HeightGrid(s, std::vector<double>(n, z), std::vector<double>(n, bed), rho);
}

}  // namespace soilbox::test
