#include "soil/detail/dem/ParticleBlocks.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "soil/detail/Constants.h"

namespace soil {

using Eigen::Vector3d;

BlockRegion BlockRegion::box(const Vector3d& lower, const Vector3d& upper) {
  BlockRegion b;
  b.shape = Shape::Box;
  b.lower = lower;
  b.upper = upper;
  return b;
}

BlockRegion BlockRegion::cylinder(const Vector3d& base, double radius, double height) {
  BlockRegion b;
  b.shape = Shape::Cylinder;
  b.base = base;
  b.radius = radius;
  b.height = height;
  return b;
}

double BlockRegion::volume() const {
  if (shape == Shape::Box) return (upper - lower).cwiseMax(0.0).prod();
  return kPi * radius * radius * std::max(height, 0.0);
}

bool BlockRegion::containsSphere(const Vector3d& c, double r) const {
  if (shape == Shape::Box)
    return ((c.array() - r) >= lower.array()).all() && ((c.array() + r) <= upper.array()).all();
  const double rho = std::hypot(c.x() - base.x(), c.y() - base.y());
  return rho + r <= radius && c.z() - r >= base.z() && c.z() + r <= base.z() + height;
}

Vector3d BlockRegion::boundsLower() const {
  if (shape == Shape::Box) return lower;
  return base - Vector3d(radius, radius, 0.0);
}

Vector3d BlockRegion::boundsUpper() const {
  if (shape == Shape::Box) return upper;
  return base + Vector3d(radius, radius, height);
}

std::vector<Vector3d> latticeBlock(const BlockRegion& region, double r, Lattice lattice, double jitter,
                                   std::uint64_t seed) {
  if (!(r > 0.0 && std::isfinite(r)) || !(jitter >= 0.0 && jitter < 1.0))
    throw std::invalid_argument("latticeBlock: needs radius > 0 and 0 <= jitter < 1");
  const double s = 2.0 * r * (1.0 + jitter);  // spacing of the sites
  const double site = 0.5 * s;                // radius a site's sphere may not leave the region by
  const Vector3d lo = region.boundsLower(), hi = region.boundsUpper();
  const bool hcp = lattice == Lattice::HexagonalClosePacked;
  const double rowPitch = hcp ? s * std::sqrt(3.0) / 2.0 : s;
  const double layerPitch = hcp ? s * std::sqrt(2.0 / 3.0) : s;
  const int layers = static_cast<int>(std::floor((hi.z() - lo.z()) / layerPitch)) + 1;
  const int rows = static_cast<int>(std::floor((hi.y() - lo.y()) / rowPitch)) + 1;
  const int columns = static_cast<int>(std::floor((hi.x() - lo.x()) / s)) + 1;
  SplitMix64 rng(seed);
  std::vector<Vector3d> out;
  for (int k = 0; k < layers; ++k)
    for (int j = 0; j < rows; ++j)
      for (int i = 0; i < columns; ++i) {
        Vector3d c(lo.x() + site + i * s, lo.y() + site + j * rowPitch, lo.z() + site + k * layerPitch);
        if (hcp) {
          c.x() += 0.5 * s * ((j % 2) + (k % 2));
          c.y() += (k % 2) * s * std::sqrt(3.0) / 6.0;
        }
        if (!region.containsSphere(c, site)) continue;
        if (jitter > 0.0) {
          Vector3d d;
          do {  // one draw per statement: argument evaluation order is unspecified
            d.x() = rng.uniform(-1.0, 1.0);
            d.y() = rng.uniform(-1.0, 1.0);
            d.z() = rng.uniform(-1.0, 1.0);
          } while (d.squaredNorm() > 1.0);
          c += jitter * r * d;
        }
        out.push_back(c);
      }
  return out;
}

std::vector<Vector3d> randomLoosePacking(const BlockRegion& region, double r, std::uint64_t seed,
                                         std::size_t maxCount) {
  if (!(r > 0.0 && std::isfinite(r))) throw std::invalid_argument("randomLoosePacking: needs radius > 0");
  const Vector3d lo = region.boundsLower() + Vector3d::Constant(r);
  const Vector3d hi = region.boundsUpper() - Vector3d::Constant(r);
  std::vector<Vector3d> out;
  if (!(lo.array() <= hi.array()).all()) return out;
  // Cells of edge 2 r: any sphere overlapping a candidate has its centre in the 27 cells around.
  const double cell = 2.0 * r;
  const Eigen::Array3i dims = (((hi - lo) / cell).array().floor().cast<int>() + 1);
  std::vector<int> head(static_cast<std::size_t>(dims.prod()), -1);
  std::vector<int> next;  // [kept] next sphere in the same cell, -1 ends the list
  auto cellOf = [&](const Vector3d& c) {
    return (((c - lo) / cell).array().floor().cast<int>()).min(dims - 1).max(0).eval();
  };
  auto index = [&](const Eigen::Array3i& q) {
    return (static_cast<std::size_t>(q.z()) * dims.y() + q.y()) * dims.x() + q.x();
  };
  SplitMix64 rng(seed);
  const double minSq = 4.0 * r * r;
  int misses = 0;
  while (out.size() < maxCount && misses < kMaxMisses) {
    Vector3d c;  // one draw per statement: argument evaluation order is unspecified
    c.x() = rng.uniform(lo.x(), hi.x());
    c.y() = rng.uniform(lo.y(), hi.y());
    c.z() = rng.uniform(lo.z(), hi.z());
    bool free = region.containsSphere(c, r);
    const Eigen::Array3i q = cellOf(c);
    for (int dz = -1; dz <= 1 && free; ++dz)
      for (int dy = -1; dy <= 1 && free; ++dy)
        for (int dx = -1; dx <= 1 && free; ++dx) {
          const Eigen::Array3i nq = q + Eigen::Array3i(dx, dy, dz);
          if ((nq < 0).any() || (nq >= dims).any()) continue;
          for (int p = head[index(nq)]; p >= 0 && free; p = next[p])
            if ((out[p] - c).squaredNorm() < minSq) free = false;
        }
    if (!free) {
      ++misses;
      continue;
    }
    misses = 0;
    const std::size_t slot = index(q);
    next.push_back(head[slot]);
    head[slot] = static_cast<int>(out.size());
    out.push_back(c);
  }
  return out;
}

}  // namespace soil
