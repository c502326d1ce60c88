#pragma once
// Particle beds from a file: sphere centres and radii that a scene loads instead of (or beside)
// blocks, so that a bed settled once, by Soilbox or by another DEM code, is re-used.
//
// Two formats, by the file's extension: CSV (`.csv`: a header line `x,y,z,r`, then one sphere a
// line, metres) and the legacy VTK POLYDATA that `soilbox run --particles-out` writes (`.vtk`:
// POINTS, and the `radius` scalars of its POINT_DATA).
#include <Eigen/Core>
#include <string>
#include <vector>

namespace soilbox {

struct SphereBed {
  std::vector<Eigen::Vector3d> centres;  ///< m
  std::vector<double> radii;             ///< m, > 0
};

/// Reads `path`. Throws InputError naming the file and the line for a file that cannot be read or
/// is not of its format, or for a sphere that is not finite or has a radius <= 0.
SphereBed readSphereBed(const std::string& path);

}  // namespace soilbox
