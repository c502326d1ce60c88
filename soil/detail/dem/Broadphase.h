#pragma once
// Broadphase for the DEM: a uniform hash grid over the particle centres, rebuilt every step in
// O(N) by a counting sort (no hash map, so nothing depends on iteration order).
//
// The cell edge is the largest diameter plus the margin, so every pair closer than
// r_i + r_j + margin lies in neighbouring cells. The margin covers the distance bodies can close
// in one step (v_max * h), which makes a closing contact known one step early (speculative).
#include <Eigen/Core>
#include <cstdint>
#include <utility>
#include <vector>

namespace soil {

class Broadphase {
 public:
  /// Pairs (i, j), i < j, whose gap r_i + r_j - |x_i - x_j| exceeds -margin; sorted by (i, j).
  /// Kept between calls (a Verlet list): the grid is searched with a wider margin, and while no
  /// particle has moved far enough since for a pair to enter it, the next calls only filter
  /// that list with the same test, so the pairs are those a fresh search gives, bit for bit.
  void findPairs(const std::vector<Eigen::Vector3d>& position, const std::vector<double>& radius,
                 double margin, std::vector<std::pair<int, int>>& pairs);

 private:
  void search(const std::vector<Eigen::Vector3d>& position, const std::vector<double>& radius, double margin,
              std::vector<std::pair<int, int>>& pairs);

  // The list's search: its margin, and the positions and radii it was made for.
  std::vector<std::pair<int, int>> candidates_;
  double candidateMargin_ = -1.0;
  std::vector<Eigen::Vector3d> candidatePosition_;
  std::vector<double> candidateRadius_;

  std::vector<Eigen::Vector3i> cell_;  // [N] integer cell of each particle
  std::vector<std::uint32_t> bucket_;  // [N] hash bucket of each particle
  std::vector<int> bucketStart_;       // [buckets + 1] offsets into order_
  std::vector<int> order_;             // [N] particles sorted by bucket, stable
  std::vector<int> neighbours_;        // scratch: partners of one particle
};

}  // namespace soil
