#include "soil/detail/HeightGrid.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "soil/detail/Hash.h"

namespace soil {

void CellRect::include(int i, int j) {
  if (empty()) {
    iMin = iMax = i;
    jMin = jMax = j;
    return;
  }
  iMin = std::min(iMin, i);
  iMax = std::max(iMax, i);
  jMin = std::min(jMin, j);
  jMax = std::max(jMax, j);
}

void CellRect::include(const CellRect& r) {
  if (r.empty()) return;
  include(r.iMin, r.jMin);
  include(r.iMax, r.jMax);
}

HeightGrid::HeightGrid(const GridSpec& spec, const std::vector<double>& surface,
                       const std::vector<double>& bedrock, double density)
    : spec_(spec) {
  const std::size_t n = static_cast<std::size_t>(spec.nx) * static_cast<std::size_t>(spec.ny);
  if (spec.nx <= 0 || spec.ny <= 0 || !(spec.dx > 0.0))
    throw std::invalid_argument("HeightGrid: grid needs nx, ny > 0 and dx > 0");
  if (surface.size() != n || bedrock.size() != n)
    throw std::invalid_argument("HeightGrid: surface and bedrock need nx*ny samples");
  if (!(density > 0.0)) throw std::invalid_argument("HeightGrid: density must be > 0");
  bedrock_ = bedrock;
  mass_.resize(n);
  density_.assign(n, density);
  height_.resize(n);
  disturbed_.assign(n, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const double depth = std::max(0.0, surface[k] - bedrock[k]);
    mass_[k] = depth * density * cellArea();
    massSum_.add(mass_[k]);
    refresh(static_cast<int>(k));
  }
  reference_ = height_;
}

void HeightGrid::refresh(int k) {
  const bool wasFinite = std::isfinite(height_[k]);
  height_[k] = bedrock_[k] + mass_[k] / (density_[k] * cellArea());
  nonFiniteHeights_ += (std::isfinite(height_[k]) ? 0 : 1) - (wasFinite ? 0 : 1);
}

void HeightGrid::setMass(int k, double kg) {
  massSum_.subtract(mass_[k]);
  mass_[k] = kg;
  massSum_.add(kg);
}

void HeightGrid::touch(int i, int j) {
  disturbed_[index(i, j)] = 1;
  touched_.include(i, j);
}

bool HeightGrid::cellAt(double x, double y, int& i, int& j) const {
  const double fx = (x - spec_.x0) / spec_.dx;
  const double fy = (y - spec_.y0) / spec_.dx;
  if (!(fx >= 0.0 && fy >= 0.0 && fx < spec_.nx && fy < spec_.ny)) return false;
  i = static_cast<int>(fx);
  j = static_cast<int>(fy);
  return true;
}

Eigen::Vector2d HeightGrid::cellCenter(int i, int j) const {
  return {spec_.x0 + (i + 0.5) * spec_.dx, spec_.y0 + (j + 0.5) * spec_.dx};
}

namespace {
// Bilinear interpolation of a cell-centred field, clamped at the border.
template <class Field>
double bilinear(const GridSpec& s, double x, double y, Field field) {
  // Undefined at an undefined point: a NaN would pass the clamps and become a wild index.
  if (std::isnan(x) || std::isnan(y)) return std::numeric_limits<double>::quiet_NaN();
  double fx = (x - s.x0) / s.dx - 0.5;
  double fy = (y - s.y0) / s.dx - 0.5;
  fx = std::clamp(fx, 0.0, static_cast<double>(s.nx - 1));
  fy = std::clamp(fy, 0.0, static_cast<double>(s.ny - 1));
  const int i0 = std::min(static_cast<int>(fx), s.nx - 2 < 0 ? 0 : s.nx - 2);
  const int j0 = std::min(static_cast<int>(fy), s.ny - 2 < 0 ? 0 : s.ny - 2);
  const int i1 = std::min(i0 + 1, s.nx - 1);
  const int j1 = std::min(j0 + 1, s.ny - 1);
  const double tx = fx - i0, ty = fy - j0;
  const double a = field(i0, j0) * (1.0 - tx) + field(i1, j0) * tx;
  const double b = field(i0, j1) * (1.0 - tx) + field(i1, j1) * tx;
  return a * (1.0 - ty) + b * ty;
}
}  // namespace

double HeightGrid::surfaceHeightAt(double x, double y) const {
  return bilinear(spec_, x, y, [this](int i, int j) { return height(i, j); });
}

double HeightGrid::bedrockHeightAt(double x, double y) const {
  return bilinear(spec_, x, y, [this](int i, int j) { return bedrock(i, j); });
}

Eigen::Vector3d HeightGrid::surfaceNormalAt(double x, double y) const {
  const double e = 0.5 * spec_.dx;
  const double dzdx = (surfaceHeightAt(x + e, y) - surfaceHeightAt(x - e, y)) / (2.0 * e);
  const double dzdy = (surfaceHeightAt(x, y + e) - surfaceHeightAt(x, y - e)) / (2.0 * e);
  return Eigen::Vector3d(-dzdx, -dzdy, 1.0).normalized();
}

double HeightGrid::removeAbove(int i, int j, double zCut) {
  const int k = index(i, j);
  const double zFloor = std::max(zCut, bedrock_[k]);
  if (height_[k] <= zFloor) return 0.0;
  const double kg = std::min(mass_[k], (height_[k] - zFloor) * density_[k] * cellArea());
  return removeMass(i, j, kg);
}

double HeightGrid::removeMass(int i, int j, double kg) {
  const int k = index(i, j);
  const double taken = std::clamp(kg, 0.0, mass_[k]);
  if (taken <= 0.0) return 0.0;
  const double before = height_[k];
  setMass(k, mass_[k] - taken);
  refresh(k);
  reference_[k] += height_[k] - before;
  touch(i, j);
  return taken;
}

double HeightGrid::squeezeOut(int i, int j, double kg) {
  const int k = index(i, j);
  const double taken = std::clamp(kg, 0.0, mass_[k]);
  if (taken <= 0.0) return 0.0;
  setMass(k, mass_[k] - taken);
  refresh(k);
  touch(i, j);
  return taken;
}

void HeightGrid::addMass(int i, int j, double kg, double arrivingDensity) {
  if (!(kg > 0.0)) return;
  const int k = index(i, j);
  const double volume = mass_[k] / density_[k] + kg / arrivingDensity;
  setMass(k, mass_[k] + kg);
  density_[k] = mass_[k] / volume;
  refresh(k);
  // Soil arriving on a rut fills it: the reference rises only where the new surface tops it.
  reference_[k] = std::max(reference_[k], height_[k]);
  touch(i, j);
}

void HeightGrid::compact(int i, int j, double newDensity) {
  const int k = index(i, j);
  if (!(newDensity > density_[k])) return;
  density_[k] = newDensity;
  refresh(k);
  touch(i, j);
}

double HeightGrid::totalMass() const { return massSum_.value(); }

double HeightGrid::totalVolume() const {
  double v = 0.0;
  for (std::size_t k = 0; k < mass_.size(); ++k) v += mass_[k] / density_[k];
  return v;
}

std::uint64_t HeightGrid::hash() const {
  Fnv1a h;
  h.mix(mass_);
  h.mix(density_);
  h.mix(reference_);
  h.mix(disturbed_);
  return h.value();
}

void HeightGrid::save(StateWriter& out) const {
  out.tag("GRID");
  out.put(spec_);
  out.put(bedrock_);
  out.put(mass_);
  out.put(density_);
  out.put(height_);
  out.put(reference_);
  out.put(disturbed_);
  out.put(touched_);
}

void HeightGrid::restore(StateReader& in) {
  in.expectTag("GRID");
  GridSpec spec;
  in.get(spec);
  if (spec.nx != spec_.nx || spec.ny != spec_.ny || spec.dx != spec_.dx || spec.x0 != spec_.x0 ||
      spec.y0 != spec_.y0)
    throw std::runtime_error("the saved grid has " + std::to_string(spec.nx) + " x " +
                             std::to_string(spec.ny) + " cells of " + std::to_string(spec.dx) +
                             " m, the scene's " + std::to_string(spec_.nx) + " x " +
                             std::to_string(spec_.ny) + " of " + std::to_string(spec_.dx) + " m");
  const std::size_t n = mass_.size();
  in.getSized(bedrock_, n, "bedrock cells");
  in.getSized(mass_, n, "cell masses");
  in.getSized(density_, n, "cell densities");
  in.getSized(height_, n, "cell heights");
  in.getSized(reference_, n, "Bekker references");
  in.getSized(disturbed_, n, "disturbed marks");
  in.get(touched_);
  massSum_ = ExactSum{};
  for (double m : mass_) massSum_.add(m);
}

CellRect HeightGrid::takeTouched() {
  CellRect r = touched_;
  touched_ = CellRect{};
  return r;
}

}  // namespace soil
