#include "soil/detail/dem/Broadphase.h"

#include <algorithm>
#include <cmath>

namespace soil {

namespace {
std::uint32_t hashCell(int x, int y, int z, std::uint32_t mask) {
  // Teschner et al. (2003), "Optimized spatial hashing for collision detection of deformable
  // objects": the usual large-prime XOR hash.
  const std::uint32_t h = (static_cast<std::uint32_t>(x) * 73856093u) ^
                          (static_cast<std::uint32_t>(y) * 19349663u) ^
                          (static_cast<std::uint32_t>(z) * 83492791u);
  return h & mask;
}

// The grid cell of a coordinate in cell units: floor(v), clamped to +-2^30 in double before the
// conversion, so that a far or non-finite particle never overflows an int (nor does a neighbour
// cell, c +- 1). Particles past the clamp share border cells: more candidate pairs, the same
// contacts (the narrowphase measures real distances).
int cellIndex(double v) {
  constexpr double kLimit = 1073741824.0;  // 2^30
  const double f = std::floor(v);
  return f >= kLimit    ? static_cast<int>(kLimit)
         : f >= -kLimit ? static_cast<int>(f)
                        : -static_cast<int>(kLimit);
}
}  // namespace

void Broadphase::findPairs(const std::vector<Eigen::Vector3d>& position, const std::vector<double>& radius,
                           double margin, std::vector<std::pair<int, int>>& pairs) {
  // A pair closer than r_i + r_j + margin now was closer than that plus the two displacements
  // when the list was made, so the list holds it while margin + 2 max|x - x_list| stays below
  // the list's margin (a relative guard of 1e-9 covers the rounding of the comparisons).
  const std::size_t n = position.size();
  bool valid = candidateMargin_ >= 0.0 && n == candidatePosition_.size() && radius == candidateRadius_;
  if (valid) {
    double moved = 0.0;
    for (std::size_t i = 0; i < n; ++i)
      moved = std::max(moved, (position[i] - candidatePosition_[i]).squaredNorm());
    const double reach = (margin + 2.0 * std::sqrt(moved)) * (1.0 + 1e-9) + 1e-12;
    valid = reach < candidateMargin_;
  }
  if (!valid) {
    // Wider by a tenth of the largest diameter, so that a settled pile keeps its list for many
    // steps; not while particles come and go (hybrid spawning), where the next step would search
    // again anyway and the wider search would only cost.
    double rMax = 0.0;
    for (double r : radius) rMax = std::max(rMax, r);
    const bool sameCount = n == candidatePosition_.size();
    candidateMargin_ = margin + (sameCount ? 0.2 * rMax : 0.0);
    search(position, radius, candidateMargin_, candidates_);
    candidatePosition_ = position;
    candidateRadius_ = radius;
  }
  // The fresh search's own test, so the result does not depend on when the list was made.
  pairs.clear();
  for (const auto& [i, j] : candidates_) {
    const double reach = radius[i] + radius[j] + margin;
    if ((position[j] - position[i]).squaredNorm() < reach * reach) pairs.emplace_back(i, j);
  }
}

void Broadphase::search(const std::vector<Eigen::Vector3d>& position, const std::vector<double>& radius,
                        double margin, std::vector<std::pair<int, int>>& pairs) {
  pairs.clear();
  const int n = static_cast<int>(position.size());
  if (n < 2) return;
  double rMax = 0.0;
  for (double r : radius) rMax = std::max(rMax, r);
  const double cellSize = 2.0 * rMax + margin;
  const double inv = 1.0 / cellSize;

  std::uint32_t buckets = 1;
  while (buckets < 2u * static_cast<std::uint32_t>(n)) buckets <<= 1;
  const std::uint32_t mask = buckets - 1;

  cell_.resize(n);
  bucket_.resize(n);
  bucketStart_.assign(buckets + 1, 0);
  order_.resize(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d& p = position[i];
    cell_[i] = Eigen::Vector3i(cellIndex(p.x() * inv), cellIndex(p.y() * inv), cellIndex(p.z() * inv));
    bucket_[i] = hashCell(cell_[i].x(), cell_[i].y(), cell_[i].z(), mask);
    ++bucketStart_[bucket_[i] + 1];
  }
  for (std::uint32_t b = 0; b < buckets; ++b) bucketStart_[b + 1] += bucketStart_[b];
  {
    std::vector<int>& fill = neighbours_;  // reused as the running insert offsets
    fill.assign(bucketStart_.begin(), bucketStart_.end() - 1);
    for (int i = 0; i < n; ++i) order_[fill[bucket_[i]]++] = i;
  }

  for (int i = 0; i < n; ++i) {
    neighbours_.clear();
    const Eigen::Vector3i& c = cell_[i];
    const Eigen::Vector3d& pi = position[i];
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const Eigen::Vector3i nc(c.x() + dx, c.y() + dy, c.z() + dz);
          const std::uint32_t b = hashCell(nc.x(), nc.y(), nc.z(), mask);
          for (int k = bucketStart_[b]; k < bucketStart_[b + 1]; ++k) {
            const int j = order_[k];
            // Colliding cells share a bucket: the cell test keeps each partner exactly once.
            if (j <= i || cell_[j] != nc) continue;
            const double reach = radius[i] + radius[j] + margin;
            if ((position[j] - pi).squaredNorm() < reach * reach) neighbours_.push_back(j);
          }
        }
    std::sort(neighbours_.begin(), neighbours_.end());
    for (int j : neighbours_) pairs.emplace_back(i, j);
  }
}

}  // namespace soil
