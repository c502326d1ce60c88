#pragma once
// Small geometric queries shared by the DEM's grid contacts and hybrid spawning.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

#include "soil/detail/HeightGrid.h"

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

/// The surface point of an oriented box nearest p: the contact the DEM makes with a tool or a box
/// wall, and the distances hybrid mode keeps from a tool.
struct BoxPoint {
  Eigen::Vector3d normal;      ///< unit, the box's outward normal there (towards p when p is outside)
  Eigen::Vector3d point;       ///< m, on the box's surface
  double distance = 0.0;       ///< m, from p to the surface, negative inside the box
  Eigen::Vector3d solidPoint;  ///< m, the point of the solid box nearest p (p itself inside)
};

/// rot: the box's local-to-world rotation, center: its centre (m), halfExtents (m). Inside, the
/// nearest face is the one of least depth (ties: the lower axis).
inline BoxPoint nearestBoxPoint(const Eigen::Vector3d& p, const Eigen::Matrix3d& rot,
                                const Eigen::Vector3d& center, const Eigen::Vector3d& halfExtents) {
  const Eigen::Vector3d& he = halfExtents;
  const Eigen::Vector3d local = rot.transpose() * (p - center);
  const Eigen::Vector3d clamped = local.cwiseMax(-he).cwiseMin(he);
  const Eigen::Vector3d d = local - clamped;
  const double dist = d.norm();
  const Eigen::Vector3d solid = center + rot * clamped;
  if (dist > 0.0) return {rot * (d / dist), solid, dist, solid};
  int k = 0;
  double best = he[0] - std::abs(local[0]);
  for (int q = 1; q < 3; ++q) {
    const double depth = he[q] - std::abs(local[q]);
    if (depth < best) best = depth, k = q;
  }
  const double sign = local[k] >= 0.0 ? 1.0 : -1.0;
  Eigen::Vector3d face = local;
  face[k] = sign * he[k];
  return {rot.col(k) * sign, center + rot * face, -best, solid};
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
  // Undefined at an undefined point: a NaN would pass the clamps and become a wild index.
  if (std::isnan(x) || std::isnan(y)) return std::numeric_limits<double>::quiet_NaN();
  const double fx = std::clamp((x - s.x0) / s.dx - 0.5, -1.0, s.nx - 1.0);
  const double fy = std::clamp((y - s.y0) / s.dx - 0.5, -1.0, s.ny - 1.0);
  const int i = static_cast<int>(std::floor(fx)), j = static_cast<int>(std::floor(fy));
  const double u = fx - i, v = fy - j;
  auto at = [&](int a, int b) { return height(std::clamp(a, 0, s.nx - 1), std::clamp(b, 0, s.ny - 1)); };
  const double h00 = at(i, j), h10 = at(i + 1, j), h11 = at(i + 1, j + 1), h01 = at(i, j + 1);
  return u >= v ? h00 + (h10 - h00) * u + (h11 - h10) * v : h00 + (h11 - h01) * u + (h01 - h00) * v;
}

/// The nearest point to p of the triangulated surface (see triangulatedHeight), searched over the
/// quads within `reach` of p in x and y; the -1 and n-1 quads are the flat strips out to the
/// grid's extent. found is false when p lies off those quads or more than reach above them.
struct SurfacePoint {
  bool found = false;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();        ///< m, nearest point
  Eigen::Vector3d faceNormal = Eigen::Vector3d::UnitZ();  ///< unit, upward normal of its triangle
  double distance = 0.0;                                  ///< m, |p - point|
  bool below = false;  ///< p lies below the surface (lower than the triangulated height)
};

template <class Height>
SurfacePoint nearestSurfacePoint(const GridSpec& s, const Height& height, const Eigen::Vector3d& p,
                                 double reach) {
  using Eigen::Vector3d;
  SurfacePoint out;
  const double fx = (p.x() - s.x0) / s.dx - 0.5;
  const double fy = (p.y() - s.y0) / s.dx - 0.5;
  const double span = reach / s.dx;
  // floor(v) clamped to [lo, hi] in double before the conversion (a far or non-finite point
  // never overflows an int; NaN gives lo, so i0 > i1 and the search is empty).
  const auto floorIn = [](double v, int lo, int hi) {
    const double f = std::floor(v);
    return f >= hi ? hi : f >= lo ? static_cast<int>(f) : lo;
  };
  const int i0 = floorIn(fx - span, -1, s.nx);
  const int i1 = floorIn(fx + span, -2, s.nx - 1);
  const int j0 = floorIn(fy - span, -1, s.ny);
  const int j1 = floorIn(fy + span, -2, s.ny - 1);
  if (i0 > i1 || j0 > j1) return out;
  auto at = [&](int i, int j) { return height(std::clamp(i, 0, s.nx - 1), std::clamp(j, 0, s.ny - 1)); };
  double top = -std::numeric_limits<double>::infinity();
  for (int j = j0; j <= j1 + 1; ++j)
    for (int i = i0; i <= i1 + 1; ++i) top = std::max(top, at(i, j));
  if (p.z() - reach > top) return out;
  auto sample = [&](int i, int j) {
    // Border strips end at the grid's extent, half a cell beyond the last sample.
    const double x = i < 0 ? s.x0 : (i >= s.nx ? s.x0 + s.nx * s.dx : s.x0 + (i + 0.5) * s.dx);
    const double y = j < 0 ? s.y0 : (j >= s.ny ? s.y0 + s.ny * s.dx : s.y0 + (j + 0.5) * s.dx);
    return Vector3d(x, y, at(i, j));
  };
  double bestSq = std::numeric_limits<double>::infinity();
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      const Vector3d p00 = sample(i, j), p10 = sample(i + 1, j), p11 = sample(i + 1, j + 1),
                     p01 = sample(i, j + 1);
      const Vector3d* tri[2][3] = {{&p00, &p10, &p11}, {&p00, &p11, &p01}};
      for (const auto& t : tri) {
        const Vector3d q = closestOnTriangle(p, *t[0], *t[1], *t[2]);
        const double dsq = (p - q).squaredNorm();
        if (dsq < bestSq) {
          bestSq = dsq;
          out.point = q;
          out.faceNormal = (*t[1] - *t[0]).cross(*t[2] - *t[0]).normalized();
        }
      }
    }
  out.found = true;
  out.distance = std::sqrt(bestSq);
  out.below = p.z() < triangulatedHeight(s, height, p.x(), p.y());
  return out;
}

}  // namespace soil
