#pragma once
// The soil's height grid: a regular grid of soil columns standing on bedrock.
//
// Design note. The state of a column is its soil *mass* (kg) and its bulk density (kg/m^3); the
// surface height is derived from them (z = z_bed + m / (rho dx^2)) and cached. Every change is a
// mass transfer (remove, add, compact), never a height edit, so the total mass changes only by
// what callers move in or out explicitly, and that is what the MassLedger checks.
//
// Frame: cell (i, j) covers x in [x0 + i dx, x0 + (i+1) dx), y in [y0 + j dx, y0 + (j+1) dx);
// its height sample sits at the cell centre. z up. Arrays are row-major, index j * nx + i.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "soil/detail/MassLedger.h"
#include "soil/detail/StateArchive.h"

namespace soil {

/// Extent and resolution of a grid.
struct GridSpec {
  int nx = 0;       ///< cells along x
  int ny = 0;       ///< cells along y
  double dx = 0.1;  ///< m, cell size (square cells)
  double x0 = 0.0;  ///< m, x of the grid's lower corner
  double y0 = 0.0;  ///< m, y of the grid's lower corner
};

/// Inclusive rectangle of cell indices; empty when iMin > iMax.
struct CellRect {
  int iMin = 1, jMin = 1, iMax = 0, jMax = 0;
  bool empty() const { return iMin > iMax || jMin > jMax; }
  void include(int i, int j);
  void include(const CellRect& r);
};

class HeightGrid {
 public:
  /// surface and bedrock: heights at cell centres (m), size nx*ny; density: initial bulk density
  /// (kg/m^3) of every column. Surface below bedrock is raised to bedrock (an empty column).
  HeightGrid(const GridSpec& spec, const std::vector<double>& surface, const std::vector<double>& bedrock,
             double density);

  const GridSpec& spec() const { return spec_; }
  int nx() const { return spec_.nx; }
  int ny() const { return spec_.ny; }
  double dx() const { return spec_.dx; }
  double cellArea() const { return spec_.dx * spec_.dx; }  ///< m^2
  int index(int i, int j) const { return j * spec_.nx + i; }
  bool inside(int i, int j) const { return i >= 0 && j >= 0 && i < spec_.nx && j < spec_.ny; }

  double height(int i, int j) const { return height_[index(i, j)]; }  ///< m, surface
  /// m, every cell's surface, row by row (index(i, j)): for bindings that read the grid in place.
  const std::vector<double>& heights() const { return height_; }
  double bedrock(int i, int j) const { return bedrock_[index(i, j)]; }  ///< m
  double density(int i, int j) const { return density_[index(i, j)]; }  ///< kg/m^3
  double mass(int i, int j) const { return mass_[index(i, j)]; }        ///< kg above bedrock
  /// m, the level Bekker sinkage is measured from; reference - height is the plastic sinkage the
  /// column has taken. Removals move it down with the surface and addMass raises it only above
  /// the old reference; compact() and squeezeOut() open a gap.
  double bekkerReference(int i, int j) const { return reference_[index(i, j)]; }
  /// True once the cell has been cut, filled, pressed or avalanched (for rendering and stats).
  bool disturbed(int i, int j) const { return disturbed_[index(i, j)] != 0; }

  /// Cell containing (x, y); false outside the grid.
  bool cellAt(double x, double y, int& i, int& j) const;
  Eigen::Vector2d cellCenter(int i, int j) const;
  /// Surface height at (x, y), bilinear between cell centres, clamped at the border.
  double surfaceHeightAt(double x, double y) const;
  /// Bedrock height at (x, y), bilinear like surfaceHeightAt.
  double bedrockHeightAt(double x, double y) const;
  /// Upward unit normal of the bilinear surface at (x, y).
  Eigen::Vector3d surfaceNormalAt(double x, double y) const;

  // ---- mass transfers: the only way the state changes -------------------------------------
  /// Removes the soil above zCut (never below bedrock) and returns its mass (kg).
  double removeAbove(int i, int j, double zCut);
  /// Removes up to `kg` from the top of the column and returns what was removed (kg).
  double removeMass(int i, int j, double kg);
  /// Removes up to `kg` from the top of the column like removeMass, but leaves the Bekker
  /// reference where it stands: soil squeezed out sideways from under a load, whose drop is plastic
  /// sinkage the column has taken as much as compaction's is. Returns what was removed (kg).
  double squeezeOut(int i, int j, double kg);
  /// Adds `kg` of soil that arrives at `arrivingDensity` (kg/m^3) on top of the column; the
  /// column's density becomes the mass-weighted mix (total mass / total volume). Soil that
  /// arrives on a rut (reference above the surface) fills it: the reference rises only where the
  /// new surface tops it. Raised with the fill, the rut's sinkage would carry over onto the fresh
  /// soil above it, and a load pressing that soil out again (squeezeOut keeps the reference) would
  /// add the fill to its sinkage every time: under a stalled dozer's track edges that ratchet
  /// reached 1.5 m of sinkage and 2.5 MPa of yield pressure (docs/physics.md).
  void addMass(int i, int j, double kg, double arrivingDensity);
  /// Compacts the column to `newDensity` (kg/m^3, >= current) at constant mass: height drops.
  void compact(int i, int j, double newDensity);

  /// kg, the exact sum of the cells' masses rounded once; O(1), kept up by every transfer.
  double totalMass() const;
  double totalVolume() const;  ///< m^3, soil volume above bedrock
  /// Cells whose cached height is non-finite (NaN or inf); O(1), kept up by every height change.
  /// With totalMass() (NaN when any cell mass is non-finite) the whole grid is checked in O(1).
  int nonFiniteHeights() const { return nonFiniteHeights_; }
  /// 64-bit FNV-1a hash of the full state (mass, density, reference, disturbed), for determinism.
  std::uint64_t hash() const;

  /// Writes the columns (mass, density, height, Bekker reference, disturbed marks, bedrock) and
  /// the touched record; restore() reads them into a grid of the same extent and rebuilds the exact
  /// mass sum (order-free, so it comes back bit for bit). Throws std::runtime_error on a mismatch.
  void save(StateWriter& out) const;
  void restore(StateReader& in);

  /// Cells changed since the last call (for the avalanche's active region); clears the record.
  CellRect takeTouched();
  const CellRect& touched() const { return touched_; }

 private:
  void refresh(int k);             // recompute the cached height of cell k
  void setMass(int k, double kg);  // every write of mass_ after construction: keeps massSum_
  void touch(int i, int j);

  GridSpec spec_;
  std::vector<double> bedrock_;          // [nx*ny] m
  std::vector<double> mass_;             // [nx*ny] kg
  std::vector<double> density_;          // [nx*ny] kg/m^3
  std::vector<double> height_;           // [nx*ny] m, cached from mass and density
  std::vector<double> reference_;        // [nx*ny] m, Bekker reference level
  std::vector<std::uint8_t> disturbed_;  // [nx*ny] 0/1
  CellRect touched_;
  ExactSum massSum_;          // of mass_
  int nonFiniteHeights_ = 0;  // cells whose height_ is not finite
};

}  // namespace soil
