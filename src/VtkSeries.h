#pragma once
// Time series for ParaView: particle snapshots as XML PolyData (.vtp) and the height field as
// XML ImageData (.vti), each series indexed by a .pvd collection file that names every
// snapshot with its simulated time, so ParaView's time controls step through the run in
// seconds. Arrays are written raw in the files' appended section (little-endian, UInt64 block
// headers): exact values, a fraction of ASCII's size and cost.
//
// The .pvd is rewritten (through a temporary file) after every snapshot, so it always lists
// exactly the snapshots already on disk.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "soil/SoilWorld.h"

namespace soilbox {

/// A .pvd collection: (time, file name relative to the .pvd) pairs.
class PvdIndex {
 public:
  explicit PvdIndex(std::string path) : path_(std::move(path)) {}
  /// Adds a dataset and rewrites the index. Throws InputError if it cannot be written.
  void add(double time, const std::string& file);
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::vector<std::pair<double, std::string>> entries_;
};

/// State of a particle in a snapshot (the `state` array).
enum class ParticleState : std::uint8_t {
  New = 0,       ///< created since the previous snapshot
  Moving = 1,    ///< |v| at or above the settle speed
  Settling = 2,  ///< |v| below the settle speed (on its way to merging, or at rest)
};

/// Particles as XML PolyData: points, one vertex cell each, and the point arrays id (UInt32,
/// creation number), radius (m), velocity (m/s, 3 components), speed (m/s) and state (UInt8,
/// ParticleState). `newAbove`: ids above it are New; `settleSpeed` (m/s) splits Moving from
/// Settling.
std::string particlesVtp(const soil::DemState& particles, double time, std::int64_t newAbove,
                         double settleSpeed);

/// The height grid as XML ImageData over the cell centres: point arrays height (m, Float32), dz
/// (m, Float32: height minus `initial`, the run's initial surface; zeros when `initial` is empty)
/// and disturbed (UInt8).
std::string terrainVti(const soil::HeightGrid& grid, const std::vector<double>& initial, double time);

}  // namespace soilbox
