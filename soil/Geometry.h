#pragma once
// Small geometric queries shared by the DEM's grid contacts and hybrid spawning.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "soil/HeightGrid.h"

namespace soil {

/// Closest point of triangle abc to p (Ericson, Real-Time Collision Detection, 2005, 5.1.5).
inline Eigen::Vector3d closestOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                         const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + ab * (d1 / (d1 - d3));
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0)
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

/// Height (m) at (x, y) of the triangulated surface the DEM collides with: the triangles through
/// the cell-centre samples height(i, j), each quad split along its (i, j)-(i+1, j+1) diagonal,
/// the border samples extended flat to the grid's extent (and beyond it). Whether a point lies
/// below the surface is decided by this, not by the side of its nearest face: at a ridge the
/// nearest point is on an edge, and the plane of either face there can put a point that lies
/// above the ground behind the face (measured: grid contacts 0.1-0.3 m deep, pushing particles out
/// through the wrong side, next to the berm's stepped columns).
template <class Height>
double triangulatedHeight(const GridSpec& s, const Height& height, double x, double y) {
  const double fx = std::clamp((x - s.x0) / s.dx - 0.5, -1.0, s.nx - 1.0);
  const double fy = std::clamp((y - s.y0) / s.dx - 0.5, -1.0, s.ny - 1.0);
  const int i = static_cast<int>(std::floor(fx)), j = static_cast<int>(std::floor(fy));
  const double u = fx - i, v = fy - j;
  auto at = [&](int a, int b) { return height(std::clamp(a, 0, s.nx - 1), std::clamp(b, 0, s.ny - 1)); };
  const double h00 = at(i, j), h10 = at(i + 1, j), h11 = at(i + 1, j + 1), h01 = at(i, j + 1);
  return u >= v ? h00 + (h10 - h00) * u + (h11 - h10) * v : h00 + (h11 - h01) * u + (h01 - h00) * v;
}

}  // namespace soil
