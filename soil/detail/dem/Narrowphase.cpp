#include "soil/detail/dem/Narrowphase.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "soil/detail/Geometry.h"

namespace soil {

namespace {

using Eigen::Vector3d;

// A contact candidate against a boundary: normal towards the particle, the boundary point
// nearest the centre, and the distance from the centre to it (negative: centre inside).
struct Touch {
  Vector3d normal;
  Vector3d surfacePoint;
  double distance;
};

// A boundary's side of the contact law: 4/3 E* (the Hertz stiffness over sqrt(R*)) and the pair's
// friction and rolling coefficients.
struct BoundaryLaw {
  double stiffnessScale;     // N/m^2
  double friction;           // -
  double rollingResistance;  // -
};

// A wall's law: its own material where set, else the settings' (DemState.h).
BoundaryLaw wallLaw(const Wall& w, const DemSettings& settings, const BoundaryLaw& fallback) {
  BoundaryLaw law = fallback;
  if (w.youngModulus || w.poissonRatio) {
    DemMaterial m = settings.boundary;
    if (w.youngModulus) m.youngModulus = *w.youngModulus;
    if (w.poissonRatio) m.poissonRatio = *w.poissonRatio;
    law.stiffnessScale = 4.0 / 3.0 * effectiveModulus(settings.particle, m);
  }
  if (w.friction) law.friction = *w.friction;
  if (w.rollingResistance) law.rollingResistance = *w.rollingResistance;
  return law;
}

class Emitter {
 public:
  Emitter(const DemState& s, std::vector<Contact>& out) : s_(s), out_(out) {}
  void boundary(int a, std::uint32_t other, int tool, const Touch& t, const BoundaryLaw& law, double margin) {
    const double r = s_.radius[a];
    const double overlap = r - t.distance;
    if (!(overlap > -margin)) return;
    Contact c;
    c.key = (static_cast<std::uint64_t>(s_.id[a]) << 32) | other;
    c.a = a;
    c.tool = tool;
    c.normal = t.normal;
    c.point = t.surfacePoint + t.normal * (0.5 * std::max(overlap, 0.0));
    c.overlap = overlap;
    c.radiusStar = r;
    c.stiffness = law.stiffnessScale * std::sqrt(r);
    c.diameter = 2.0 * r;
    c.friction = law.friction;
    c.rollingResistance = law.rollingResistance;
    out_.push_back(c);
  }

 private:
  const DemState& s_;
  std::vector<Contact>& out_;
};

Touch boxTouch(const Vector3d& p, const Eigen::Matrix3d& rot, const Vector3d& center, const Vector3d& he) {
  const BoxPoint b = nearestBoxPoint(p, rot, center, he);
  return {b.normal, b.point, b.distance};
}

Touch cylinderOutsideTouch(const Vector3d& p, const Wall& w) {
  const Vector3d rel = p - w.center;
  const double axial = w.axis.dot(rel);
  const Vector3d radialVec = rel - axial * w.axis;
  const double rho = radialVec.norm();
  const Vector3d radialDir = rho > 0.0 ? Vector3d(radialVec / rho) : Vector3d(w.axis.unitOrthogonal());
  const double ca = std::clamp(axial, -w.halfHeight, w.halfHeight);
  const double cr = std::min(rho, w.radius);
  const Vector3d q = w.center + ca * w.axis + cr * radialDir;
  const Vector3d d = p - q;
  const double dist = d.norm();
  if (dist > 0.0) return {d / dist, q, dist};
  const double sideDepth = w.radius - rho;
  const double capDepth = w.halfHeight - std::abs(axial);
  if (sideDepth < capDepth) return {radialDir, w.center + axial * w.axis + w.radius * radialDir, -sideDepth};
  const double sign = axial >= 0.0 ? 1.0 : -1.0;
  return {w.axis * sign, w.center + sign * w.halfHeight * w.axis + radialVec, -capDepth};
}

// Grid surface: the closest point over the triangles near the centre, see Narrowphase.h. A centre
// below the surface is pushed out along the nearest face.
bool gridTouch(const HeightGrid& g, const Vector3d& p, double reach, Touch& t) {
  const SurfacePoint q = nearestSurfacePoint(
      g.spec(), [&g](int i, int j) { return g.height(i, j); }, p, reach);
  if (!q.found) return false;
  if (q.below) {
    t = {q.faceNormal, q.point, -q.distance};
  } else if (q.distance > 0.0) {
    t = {(p - q.point) / q.distance, q.point, q.distance};
  } else {
    t = {q.faceNormal, q.point, 0.0};
  }
  return true;
}

}  // namespace

void buildContacts(const DemState& s, const DemSettings& settings, const std::vector<Wall>& walls,
                   const std::vector<ToolShape>& tools, const HeightGrid* grid,
                   const std::vector<std::pair<int, int>>& pairs, const ContactMargins& margins,
                   std::vector<Contact>& out) {
  out.clear();
  const double particleScale = 4.0 / 3.0 * effectiveModulus(settings.particle, settings.particle);
  const BoundaryLaw boundaryLaw{4.0 / 3.0 * effectiveModulus(settings.particle, settings.boundary),
                                settings.friction, settings.rollingResistance};
  // Kept between calls (one per thread), so that a step allocates nothing once it has grown.
  thread_local std::vector<BoundaryLaw> wallLaws;
  wallLaws.clear();
  for (const Wall& w : walls) wallLaws.push_back(wallLaw(w, settings, boundaryLaw));
  Emitter emit(s, out);
  const int n = static_cast<int>(s.position.size());
  std::size_t pairCursor = 0;
  for (int a = 0; a < n; ++a) {
    const Vector3d& pa = s.position[a];
    const double ra = s.radius[a];
    for (; pairCursor < pairs.size() && pairs[pairCursor].first == a; ++pairCursor) {
      const int b = pairs[pairCursor].second;
      const Vector3d d = pa - s.position[b];
      const double dist = d.norm();
      const double rb = s.radius[b];
      const double overlap = ra + rb - dist;
      if (!(overlap > -margins.particle)) continue;
      Contact c;
      c.key = (static_cast<std::uint64_t>(s.id[a]) << 32) | s.id[b];
      c.a = a;
      c.b = b;
      c.normal = dist > 0.0 ? Vector3d(d / dist) : Vector3d::UnitZ();
      c.point = pa - c.normal * (ra - 0.5 * overlap);
      c.overlap = overlap;
      c.radiusStar = ra * rb / (ra + rb);
      c.stiffness = particleScale * std::sqrt(c.radiusStar);
      c.diameter = ra + rb;
      c.friction = settings.friction;
      c.rollingResistance = settings.rollingResistance;
      out.push_back(c);
    }
    for (std::size_t k = 0; k < tools.size(); ++k) {
      const ToolShape& tool = tools[k];
      const Touch t = boxTouch(pa, tool.pose.linear(), tool.pose.translation(), tool.halfExtents);
      emit.boundary(a, kKeyTool + static_cast<std::uint32_t>(k), static_cast<int>(k), t, boundaryLaw,
                    margins.tool[k]);
    }
    for (std::size_t k = 0; k < walls.size(); ++k) {
      if (!s.wallActive[k]) continue;
      const Wall& w = walls[k];
      const std::uint32_t base = kKeyWall + 8u * static_cast<std::uint32_t>(k);
      const double m = margins.boundary;
      const BoundaryLaw& law = wallLaws[k];
      switch (w.kind) {
        case WallKind::Plane: {
          const double dist = w.axis.dot(pa - w.center);
          emit.boundary(a, base, -1, {w.axis, pa - w.axis * dist, dist}, law, m);
          break;
        }
        case WallKind::Box: {
          if (!w.containsParticles) {
            emit.boundary(a, base, -1, boxTouch(pa, w.rotation, w.center, w.halfExtents), law, m);
            break;
          }
          const Vector3d local = w.rotation.transpose() * (pa - w.center);
          for (int q = 0; q < 3; ++q)
            for (int side = 0; side < 2; ++side) {
              const double sign = side == 0 ? -1.0 : 1.0;
              const double dist = w.halfExtents[q] - sign * local[q];
              const Vector3d normal = -sign * w.rotation.col(q);
              emit.boundary(a, base + static_cast<std::uint32_t>(2 * q + side), -1,
                            {normal, pa - normal * dist, dist}, law, m);
            }
          break;
        }
        case WallKind::Cylinder: {
          if (!w.containsParticles) {
            emit.boundary(a, base, -1, cylinderOutsideTouch(pa, w), law, m);
            break;
          }
          const Vector3d rel = pa - w.center;
          const double axial = w.axis.dot(rel);
          const Vector3d radialVec = rel - axial * w.axis;
          const double rho = radialVec.norm();
          if (rho > 0.0) {
            const Vector3d normal = -radialVec / rho;
            const double dist = w.radius - rho;
            emit.boundary(a, base, -1, {normal, pa - normal * dist, dist}, law, m);
          }
          emit.boundary(a, base + 1, -1, {w.axis, pa - w.axis * (w.halfHeight + axial), w.halfHeight + axial},
                        law, m);
          emit.boundary(a, base + 2, -1,
                        {-w.axis, pa + w.axis * (w.halfHeight - axial), w.halfHeight - axial}, law, m);
          break;
        }
      }
    }
    if (grid) {
      Touch t;
      if (gridTouch(*grid, pa, ra + margins.boundary, t))
        emit.boundary(a, kKeyGrid, -1, t, boundaryLaw, margins.boundary);
    }
  }
}

}  // namespace soil
