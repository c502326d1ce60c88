#include "soil/detail/Excavation.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include "soil/detail/Constants.h"

namespace soil {

namespace {

// The earthmoving equation's wedge needs a face that leans neither flat nor far over: below 20 deg
// the "blade" is a sledge, above 110 deg the wedge above the face degenerates (D -> 0).
constexpr double kMinRake = degToRad(20.0);
constexpr double kMaxRake = degToRad(110.0);

// Inclusive range of cell indices whose centres lie in [xMin, xMax] x [yMin, yMax], clamped to the
// grid; empty when iMin > iMax (also for a non-finite box, which then cuts nothing).
CellRect centresIn(const HeightGrid& grid, double xMin, double xMax, double yMin, double yMax) {
  const GridSpec& s = grid.spec();
  auto index = [](double f, int n) { return static_cast<int>(std::clamp(f, -1.0, static_cast<double>(n))); };
  CellRect r;
  if (!(std::isfinite(xMin) && std::isfinite(xMax) && std::isfinite(yMin) && std::isfinite(yMax))) return r;
  r.iMin = std::max(0, index(std::ceil((xMin - s.x0) / s.dx - 0.5), s.nx));
  r.iMax = std::min(s.nx - 1, index(std::floor((xMax - s.x0) / s.dx - 0.5), s.nx));
  r.jMin = std::max(0, index(std::ceil((yMin - s.y0) / s.dx - 0.5), s.ny));
  r.jMax = std::min(s.ny - 1, index(std::floor((yMax - s.y0) / s.dx - 0.5), s.ny));
  return r;
}

// Local x bounds of the widened box: the margin on both faces, plus the distance the box moved
// along its x in the last step on its trailing side (the footprint covers what the box swept).
struct XBounds {
  double back, front;  // m, local x of the back and front of the widened box
};

XBounds widenedX(const ToolShape& tool, double margin, double h) {
  const double vx = tool.pose.linear().col(0).dot(tool.linearVelocity) * h;
  const double hx = tool.halfExtents.x();
  return {-hx - margin - std::max(0.0, vx), hx + margin + std::max(0.0, -vx)};
}

bool bottomAt(const ToolShape& tool, const XBounds& xb, double x, double y, double& zBottom) {
  const Eigen::Matrix3d& rot = tool.pose.linear();
  const Eigen::Vector3d a = rot.transpose() * (Eigen::Vector3d(x, y, 0.0) - tool.pose.translation());
  const Eigen::Vector3d b = rot.row(2).transpose();  // world up in local coordinates
  const Eigen::Vector3d lo(xb.back, -tool.halfExtents.y(), -tool.halfExtents.z());
  const Eigen::Vector3d hi(xb.front, tool.halfExtents.y(), tool.halfExtents.z());
  double tLo = -std::numeric_limits<double>::infinity();
  double tHi = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    if (std::fabs(b[k]) < 1e-12) {
      if (a[k] < lo[k] || a[k] > hi[k]) return false;
      continue;
    }
    double t1 = (lo[k] - a[k]) / b[k], t2 = (hi[k] - a[k]) / b[k];
    if (t1 > t2) std::swap(t1, t2);
    tLo = std::max(tLo, t1);
    tHi = std::min(tHi, t2);
  }
  if (tLo > tHi) return false;
  zBottom = tLo;
  return true;
}

PushFrame frameOf(const ToolShape& tool, const XBounds& xb) {
  PushFrame f;
  f.origin = tool.pose.translation().head<2>();
  const Eigen::Vector2d ax = tool.pose.linear().col(0).head<2>();
  // A tool whose push axis is vertical pushes nowhere in particular; world +x keeps it defined.
  f.along = ax.norm() > 1e-9 ? Eigen::Vector2d(ax.normalized()) : Eigen::Vector2d::UnitX();
  f.across = Eigen::Vector2d(-f.along.y(), f.along.x());
  f.front = -std::numeric_limits<double>::infinity();
  f.back = std::numeric_limits<double>::infinity();
  const Eigen::Vector3d& e = tool.halfExtents;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d local((c & 1) ? xb.front : xb.back, (c & 2) ? e.y() : -e.y(),
                                (c & 4) ? e.z() : -e.z());
    const double s = ((tool.pose * local).head<2>() - f.origin).dot(f.along);
    f.front = std::max(f.front, s);
    f.back = std::min(f.back, s);
  }
  return f;
}

DeformationZone zoneOf(const ToolShape& tool, const HeightGrid& grid, const XBounds& xb) {
  DeformationZone z;
  z.frame = frameOf(tool, xb);
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d hi = -lo;
  const Eigen::Vector3d& e = tool.halfExtents;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d local((c & 1) ? xb.front : xb.back, (c & 2) ? e.y() : -e.y(),
                                (c & 4) ? e.z() : -e.z());
    const Eigen::Vector2d p = (tool.pose * local).head<2>();
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const CellRect r = centresIn(grid, lo.x(), hi.x(), lo.y(), hi.y());
  for (int j = r.jMin; j <= r.jMax; ++j) {
    for (int i = r.iMin; i <= r.iMax; ++i) {
      const Eigen::Vector2d p = grid.cellCenter(i, j);
      double zb = 0.0;
      if (!bottomAt(tool, xb, p.x(), p.y(), zb)) continue;
      const double floor = std::max(zb, grid.bedrock(i, j));
      const double above = grid.height(i, j) - floor;
      if (!(above > 0.0)) continue;
      const double kg = std::min(grid.mass(i, j), above * grid.density(i, j) * grid.cellArea());
      if (!(kg > 0.0)) continue;
      z.cells.push_back({i, j, floor, kg});
      z.mass += kg;
    }
  }
  return z;
}

// The level x at which w x + r sum_k max(0, x - b_k) = c, for b sorted ascending, w >= 0, r > 0
// (the left side rises with x; with w = 0, c > 0 and b non-empty). Solved exactly, piece by piece:
// on the piece where the m lowest b_k are below x, x = (c + r S_m) / (w + r m).
double fillLevel(const std::vector<double>& b, double w, double r, double c) {
  double sum = 0.0;
  double x = w > 0.0 ? c / w : b.front();
  for (std::size_t m = 0; m < b.size(); ++m) {
    if (w > 0.0 && m == 0 && x <= b[0]) return x;
    sum += b[m];
    x = (c + r * sum) / (w + r * static_cast<double>(m + 1));
    if (m + 1 == b.size() || x <= b[m + 1]) return x;
  }
  return x;
}

// Removes the component of f that points along the velocity v of its point of application: the
// soil takes energy from the tool, it never gives any.
Eigen::Vector3d passive(const Eigen::Vector3d& f, const Eigen::Vector3d& v) {
  const double p = f.dot(v);
  const double vv = v.squaredNorm();
  if (p <= 0.0 || vv <= 0.0) return f;
  return f - (p / vv) * v;
}

}  // namespace

DeformationZone findDeformationZone(const ToolShape& tool, const HeightGrid& grid, double margin, double h) {
  return zoneOf(tool, grid, widenedX(tool, margin, h));
}

namespace {

// Minimises p over x in (lo, hi): a coarse scan for the bracket, then golden-section refinement
// inside it (the spiral's objective is smooth and unimodal on its physical range; the scan guards
// against a start outside it). Returns x, or NaN where p is nowhere finite.
template <class P>
double minimise(double lo, double hi, int scan, const P& p) {
  const double step = (hi - lo) / scan;
  double best = std::numeric_limits<double>::quiet_NaN(), bestP = std::numeric_limits<double>::infinity();
  for (int k = 1; k < scan; ++k) {
    const double x = lo + k * step, v = p(x);
    if (v < bestP) {
      bestP = v;
      best = x;
    }
  }
  if (!std::isfinite(bestP)) return best;
  double a = best - step, b = best + step;
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int it = 0; it < 60; ++it) {
    const double x1 = b - g * (b - a), x2 = a + g * (b - a);
    if (p(x1) < p(x2)) {
      b = x2;
    } else {
      a = x1;
    }
  }
  return p(0.5 * (a + b)) < bestP ? 0.5 * (a + b) : best;
}

// Reece's planar wedge at failure angle b; false where the wedge does not exist (D <= 0 or no area).
bool planarFactors(double rake, double phi, double delta, double b, EarthmovingFactors& f) {
  const double ad = rake + delta;
  const double cotBP = 1.0 / std::tan(b + phi);
  const double d = std::cos(ad) + std::sin(ad) * cotBP;
  const double wedge = 1.0 / std::tan(rake) + 1.0 / std::tan(b);
  if (!(d > 1e-9) || !(wedge > 0.0)) return false;
  f.nGamma = wedge / (2.0 * d);
  f.nQ = wedge / d;
  f.nC = std::max(0.0, (1.0 + cotBP / std::tan(b)) / d);
  f.reach = 1.0 / std::tan(b);
  f.logSpiral = false;
  return true;
}

// Terzaghi's log-spiral mechanism (see the note in the header) for a unit depth, the face's top A at
// the origin, x along the push, z up; the spiral's centre O = A - t u on the Rankine zone's slip
// line u through A. False where the mechanism does not close.
bool spiralFactors(double rake, double phi, double delta, double t, EarthmovingFactors& f) {
  const double psi = 0.25 * kPi - 0.5 * phi, tanPhi = std::tan(phi);
  const double kr = std::pow(std::tan(0.25 * kPi + 0.5 * phi), 2.0);
  const Eigen::Vector2d u(std::cos(psi), -std::sin(psi));
  const Eigen::Vector2d o = -t * u, b(1.0 / std::tan(rake), -1.0);
  const Eigen::Vector2d ob = b - o;
  const double thetaB = std::atan2(ob.y(), ob.x()), span = -psi - thetaB;
  if (!(span > 0.0 && span < kPi)) return false;
  const double rB = ob.norm(), rC = rB * std::exp(span * tanPhi);
  const Eigen::Vector2d c = o + rC * u;
  const double h = -c.y();  // depth of C, the Rankine zone's vertex
  if (!(h > 1e-9 && c.x() > std::max(0.0, b.x()))) return false;
  // Area and centroid of the block A, B, spiral, C, E = (C_x, 0) (shoelace over the traced outline).
  constexpr int kSegments = 64;
  std::array<Eigen::Vector2d, kSegments + 4> poly;
  poly[0] = Eigen::Vector2d::Zero();
  for (int k = 0; k <= kSegments; ++k) {
    const double th = thetaB + span * k / kSegments;
    poly[static_cast<std::size_t>(k + 1)] =
        o + rB * std::exp((th - thetaB) * tanPhi) * Eigen::Vector2d(std::cos(th), std::sin(th));
  }
  poly[kSegments + 2] = Eigen::Vector2d(c.x(), 0.0);
  poly[kSegments + 3] = poly[0];
  double area2 = 0.0;
  Eigen::Vector2d centroid6 = Eigen::Vector2d::Zero();
  for (std::size_t k = 0; k + 1 < poly.size(); ++k) {
    const double cr = poly[k].x() * poly[k + 1].y() - poly[k + 1].x() * poly[k].y();
    area2 += cr;
    centroid6 += cr * (poly[k] + poly[k + 1]);
  }
  const double area = 0.5 * std::fabs(area2);
  const Eigen::Vector2d centroid = centroid6 / (3.0 * area2);
  // Moments about O (counterclockwise positive) of unit forces; the spiral's friction passes
  // through O, its cohesion c r^2 dtheta resists the motion.
  auto moment = [&](const Eigen::Vector2d& at, const Eigen::Vector2d& force) {
    const Eigen::Vector2d r = at - o;
    return r.x() * force.y() - r.y() * force.x();
  };
  const Eigen::Vector2d push(std::sin(rake + delta), std::cos(rake + delta));
  const Eigen::Vector2d face = -b;  // from the edge B up to A
  const double armGamma = moment(b + face / 3.0, push), armHalf = moment(b + 0.5 * face, push);
  if (!(armGamma > 1e-12 && armHalf > 1e-12)) return false;
  const Eigen::Vector2d down(0.0, -1.0), back(-1.0, 0.0);
  const double mGamma =
      moment(centroid, area * down) + moment(c + Eigen::Vector2d(0.0, h / 3.0), 0.5 * kr * h * h * back);
  const double mQ = moment(Eigen::Vector2d(0.5 * c.x(), 0.0), c.x() * down) +
                    moment(c + Eigen::Vector2d(0.0, h / 2.0), kr * h * back);
  const double spiralC =
      tanPhi > 1e-9 ? rB * rB * std::expm1(2.0 * span * tanPhi) / (2.0 * tanPhi) : rB * rB * span;
  const double mC = moment(c + Eigen::Vector2d(0.0, h / 2.0), 2.0 * std::sqrt(kr) * h * back) - spiralC;
  f.nGamma = -mGamma / armGamma;
  f.nQ = -mQ / armHalf;
  f.nC = std::max(0.0, -mC / armHalf);
  f.reach = c.x() + h / std::tan(psi) - b.x();
  f.logSpiral = true;
  return f.nGamma > 0.0 && f.nQ > 0.0;
}

}  // namespace

EarthmovingFactors earthmovingFactors(double rake, double phi, double delta, double weightTerm,
                                      double cohesionTerm, double surchargeTerm, PassiveFailure mechanisms) {
  const bool weighted = weightTerm > 0.0 || cohesionTerm > 0.0 || surchargeTerm > 0.0;
  auto objective = [&](const EarthmovingFactors& f) {
    return weighted ? weightTerm * f.nGamma + cohesionTerm * f.nC + surchargeTerm * f.nQ : f.nGamma;
  };
  constexpr double kInf = std::numeric_limits<double>::infinity();
  EarthmovingFactors best, f;
  double bestP = kInf;
  // The planar wedge over its failure angle b (the spiral's limit as its centre goes to infinity).
  // A coarse scan for the bracket, then golden-section refinement inside it: P(b) is smooth and
  // unimodal on the physical range, the scan only guards against a start outside it. Its own loop,
  // not minimise(), whose rounding differs: the default (planar) load, and the golden values pinned
  // on it, stay bit for bit.
  constexpr double kStep = degToRad(0.5);
  double bestB = 0.0;
  for (double b = kStep; b < degToRad(90.0); b += kStep) {
    if (planarFactors(rake, phi, delta, b, f) && objective(f) < bestP) {
      bestP = objective(f);
      best = f;
      bestB = b;
    }
  }
  if (std::isfinite(bestP)) {
    double lo = std::max(1e-6, bestB - kStep);
    double hi = std::min(degToRad(90.0) - 1e-6, bestB + kStep);
    const double g = 0.5 * (std::sqrt(5.0) - 1.0);
    for (int it = 0; it < 60; ++it) {
      const double b1 = hi - g * (hi - lo), b2 = lo + g * (hi - lo);
      const double p1 = planarFactors(rake, phi, delta, b1, f) ? objective(f) : kInf;
      const double p2 = planarFactors(rake, phi, delta, b2, f) ? objective(f) : kInf;
      if (p1 < p2) {
        hi = b2;
      } else {
        lo = b1;
      }
    }
    if (planarFactors(rake, phi, delta, 0.5 * (lo + hi), f) && objective(f) < bestP) {
      bestP = objective(f);
      best = f;
    }
  }
  if (mechanisms == PassiveFailure::Planar) return best;
  // The log spiral over its centre's distance t (per metre of depth, on a log scale: 1e-3 .. 1e3).
  const double lt = minimise(-3.0, 3.0, 120, [&](double x) {
    return spiralFactors(rake, phi, delta, std::pow(10.0, x), f) ? objective(f) : kInf;
  });
  if (std::isfinite(lt) && spiralFactors(rake, phi, delta, std::pow(10.0, lt), f) && objective(f) < bestP)
    best = f;
  return best;
}

GridExcavator::GridExcavator(const SoilSettings& s) : settings_(s) {}

void GridExcavator::save(StateWriter& out) const {
  out.tag("BANK");
  out.put(bank_);
}

void GridExcavator::restore(StateReader& in, const HeightGrid& grid) {
  in.expectTag("BANK");
  in.get(bank_);
  if (!bank_.empty() && bank_.size() != static_cast<std::size_t>(grid.nx()) * grid.ny())
    throw std::runtime_error("the saved bank levels do not cover the scene's grid");
}

void GridExcavator::trackBank(const HeightGrid& grid) {
  const std::size_t n = static_cast<std::size_t>(grid.nx()) * static_cast<std::size_t>(grid.ny());
  if (bank_.size() == n) return;
  bank_.resize(n);
  for (int j = 0; j < grid.ny(); ++j)
    for (int i = 0; i < grid.nx(); ++i) bank_[grid.index(i, j)] = grid.height(i, j);
}

ToolLoad GridExcavator::cuttingLoad(const ToolShape& tool, const HeightGrid& grid,
                                    const DeformationZone& zone, const DemState& particles) {
  trackBank(grid);
  for (const CutCell& cell : zone.cells) {
    const int k = grid.index(cell.i, cell.j);
    bank_[k] = std::min(bank_[k], std::min(grid.height(cell.i, cell.j), cell.cutHeight));
  }
  const double sigma = zone.frame.along.dot(tool.linearVelocity.head<2>()) < 0.0 ? -1.0 : 1.0;
  ExcavationStep unused;
  return resistance(tool, grid, zone.frame, sigma, false, &particles, unused);
}

ZoneCut cutZone(const ToolShape& tool, const DeformationZone& zone, HeightGrid& grid) {
  const PushFrame& frame = zone.frame;
  ZoneCut out;
  out.sigma = frame.along.dot(tool.linearVelocity.head<2>()) < 0.0 ? -1.0 : 1.0;
  const double lead = out.sigma > 0.0 ? frame.front : frame.back;
  const std::size_t n = zone.cells.size();
  out.taken.assign(n, 0.0);
  out.target.assign(n, -1);
  for (std::size_t c = 0; c < n; ++c) {
    const CutCell& cell = zone.cells[c];
    out.taken[c] = grid.removeAbove(cell.i, cell.j, cell.cutHeight);
    if (!(out.taken[c] > 0.0)) continue;
    out.mass += out.taken[c];
    ++out.cellsCut;
    // Straight ahead to the cell one cell size beyond the leading extent: that cell's centre is at
    // least (1 - 1/sqrt 2) dx outside the footprint whatever the yaw.
    const Eigen::Vector2d p = grid.cellCenter(cell.i, cell.j);
    const double s = (p - frame.origin).dot(frame.along);
    const Eigen::Vector2d ahead = p + (lead + out.sigma * grid.dx() - s) * frame.along;
    int ti = 0, tj = 0;
    if (grid.cellAt(ahead.x(), ahead.y(), ti, tj)) out.target[c] = grid.index(ti, tj);
  }
  return out;
}

void GridExcavator::depositAhead(const ToolShape& tool, const DeformationZone& zone, const ZoneCut& cut,
                                 const std::vector<double>& share, HeightGrid& grid,
                                 MassLedger& ledger) const {
  std::vector<int> sources;  // the berm-row cells that received soil, unique after the loop
  for (std::size_t c = 0; c < share.size(); ++c) {
    if (!(share[c] > 0.0)) continue;
    if (cut.target[c] >= 0) {
      grid.addMass(cut.target[c] % grid.nx(), cut.target[c] / grid.nx(), share[c],
                   settings_.material.looseDensity);
      sources.push_back(cut.target[c]);
    } else {
      ledger.leftDomain += share[c];
    }
  }
  std::sort(sources.begin(), sources.end());
  sources.erase(std::unique(sources.begin(), sources.end()), sources.end());
  cascade(tool, grid, ledger, zone.frame, cut.sigma, std::move(sources));
}

ExcavationStep GridExcavator::step(const ToolShape& tool, HeightGrid& grid, MassLedger& ledger, double h) {
  ExcavationStep out;
  trackBank(grid);
  const double dx = grid.dx();
  const DeformationZone zone = findDeformationZone(tool, grid, settings_.excavation.marginCells * dx, h);
  const ZoneCut cut = cutZone(tool, zone, grid);
  for (const CutCell& cell : zone.cells) {
    const int k = grid.index(cell.i, cell.j);
    bank_[k] = std::min(bank_[k], grid.height(cell.i, cell.j));
  }
  out.cutMass = cut.mass;
  out.cellsCut = cut.cellsCut;
  depositAhead(tool, zone, cut, cut.taken, grid, ledger);
  out.load = resistance(tool, grid, zone.frame, cut.sigma, true, nullptr, out);
  return out;
}

void GridExcavator::cascade(const ToolShape& tool, HeightGrid& grid, MassLedger& ledger,
                            const PushFrame& frame, double sigma, std::vector<int> sources) const {
  if (sources.empty()) return;
  const double dx = grid.dx();
  const double area = grid.cellArea();
  const double tanRepose = std::tan(degToRad(settings_.material.reposeAngleDeg));
  const double rhoLoose = settings_.material.looseDensity;
  const Eigen::Vector3d& e = tool.halfExtents;
  const double lead = sigma > 0.0 ? frame.front : frame.back;
  const double trail = sigma > 0.0 ? frame.back : frame.front;
  const double reach = settings_.excavation.cascadeReachBladeHeights * 2.0 * e.z() / tanRepose;
  // The blade's span across the push and its top edge on the leading face, from its corners.
  const Eigen::Vector3d topA = tool.pose * Eigen::Vector3d(sigma * e.x(), -e.y(), e.z());
  const Eigen::Vector3d topB = tool.pose * Eigen::Vector3d(sigma * e.x(), e.y(), e.z());
  const double tA = (topA.head<2>() - frame.origin).dot(frame.across);
  const double tB = (topB.head<2>() - frame.origin).dot(frame.across);
  double tLo = std::numeric_limits<double>::infinity(), tHi = -tLo;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d local((c & 1) ? e.x() : -e.x(), (c & 2) ? e.y() : -e.y(), (c & 4) ? e.z() : -e.z());
    const double t = ((tool.pose * local).head<2>() - frame.origin).dot(frame.across);
    tLo = std::min(tLo, t);
    tHi = std::max(tHi, t);
  }
  auto topAt = [&](double t) {
    if (std::fabs(tB - tA) < 1e-9) return std::min(topA.z(), topB.z());
    const double u = std::clamp((t - tA) / (tB - tA), 0.0, 1.0);
    return topA.z() + u * (topB.z() - topA.z());
  };
  auto acrossOf = [&](int k) {
    return (grid.cellCenter(k % grid.nx(), k / grid.nx()) - frame.origin).dot(frame.across);
  };
  // Middle of the blade outwards, so that neither end gets the first pick of the ground ahead.
  const double tMid = 0.5 * (tLo + tHi);
  std::sort(sources.begin(), sources.end(), [&](int a, int b) {
    const double da = std::fabs(acrossOf(a) - tMid), db = std::fabs(acrossOf(b) - tMid);
    return da != db ? da < db : a < b;
  });

  struct Receiver {
    double base;  // m, height the arriving soil fills from: surface + tan(repose) * distance
    int i, j;     // cell; outside the grid for soil that rolls off it
  };
  std::vector<Receiver> receivers;
  std::vector<double> bases;
  for (const int k : sources) {
    const int i0 = k % grid.nx(), j0 = k / grid.nx();
    const double h0 = grid.height(i0, j0);
    const double floor0 = std::max(std::min(bank_[static_cast<std::size_t>(k)], h0), grid.bedrock(i0, j0));
    if (!(h0 > floor0)) continue;
    // On level ground no soil lands farther than the toe of a repose slope from the source's top.
    const double radius = std::min(reach, (h0 - floor0) / tanRepose + dx);
    // Clipped to the grid's half-perimeter (range-checked before the conversion): no cone reaches
    // farther over a site, and a flat repose angle must not make the square unbounded.
    const int spanLimit = grid.nx() + grid.ny();
    const double cells = std::ceil(radius / dx);
    const int span = cells < static_cast<double>(spanLimit) ? static_cast<int>(cells) : spanLimit;
    const Eigen::Vector2d p0 = grid.cellCenter(i0, j0);
    receivers.clear();
    for (int j = j0 - span; j <= j0 + span; ++j) {
      for (int i = i0 - span; i <= i0 + span; ++i) {
        if (i == i0 && j == j0) continue;
        const Eigen::Vector2d p = p0 + dx * Eigen::Vector2d(i - i0, j - j0);
        const double d = (p - p0).norm();
        if (d > radius) continue;
        const Eigen::Vector2d q = p - frame.origin;
        const double t = q.dot(frame.across);
        // Ahead of the leading face, or beside the blade: never onto the footprint.
        if (!(sigma * (q.dot(frame.along) - lead) > 0.0 || t < tLo || t > tHi)) continue;
        // Beyond the border the ground continues at the border cell's height and keeps nothing.
        const int ci = std::clamp(i, 0, grid.nx() - 1), cj = std::clamp(j, 0, grid.ny() - 1);
        const double base = grid.height(ci, cj) + tanRepose * d;
        if (base < h0) receivers.push_back({base, i, j});
      }
    }
    if (receivers.empty()) continue;
    std::sort(receivers.begin(), receivers.end(), [](const Receiver& a, const Receiver& b) {
      return a.base != b.base ? a.base < b.base : (a.j != b.j ? a.j < b.j : a.i < b.i);
    });
    bases.resize(receivers.size());
    for (std::size_t r = 0; r < receivers.size(); ++r) bases[r] = receivers[r].base;
    // The source's top falls to the level H at which what it gives fills the receivers up to the
    // repose cone below H: rho_0 (h0 - H) = rho_loose sum max(0, H - base).
    const double ratio = rhoLoose / grid.density(i0, j0);
    const double level = fillLevel(bases, 1.0, ratio, h0);
    const double top = topAt((p0 - frame.origin).dot(frame.across));
    const double kept = std::max(floor0, std::min(level, top));
    const double given = grid.density(i0, j0) * area * (h0 - kept);
    if (!(given > 0.0)) continue;
    // Only bank soil would keep the source above the level: the receivers get what there is.
    const double fill = kept > level ? fillLevel(bases, 0.0, 1.0, given / (rhoLoose * area)) : kept;
    const bool capped = kept < level;
    const double taken = grid.removeMass(i0, j0, given);
    // The receivers below the fill level: at least the lowest, so that no rounding strands soil.
    std::size_t wet = 1;
    while (wet < receivers.size() && fill > receivers[wet].base) ++wet;
    double placed = 0.0;
    for (std::size_t r = 0; r < wet; ++r) {
      const Receiver& rc = receivers[r];
      // Without the top's cap the last receiver takes the rest, so the books close exactly.
      const double kg = r + 1 == wet && !capped
                            ? taken - placed
                            : std::min(taken - placed, rhoLoose * area * std::max(0.0, fill - rc.base));
      placed += kg;
      if (grid.inside(rc.i, rc.j)) {
        grid.addMass(rc.i, rc.j, kg, rhoLoose);
      } else {
        ledger.leftDomain += kg;
      }
    }
    // What stood above the blade's top edge falls over it, behind the trailing face.
    const double over = taken - placed;
    if (!capped || !(over > 0.0)) continue;
    const Eigen::Vector2d behind =
        p0 + (trail - sigma * dx - (p0 - frame.origin).dot(frame.along)) * frame.along;
    int bi = 0, bj = 0;
    if (grid.cellAt(behind.x(), behind.y(), bi, bj)) {
      grid.addMass(bi, bj, over, rhoLoose);
    } else {
      ledger.leftDomain += over;
    }
  }
}

ToolLoad GridExcavator::resistance(const ToolShape& tool, const HeightGrid& grid, const PushFrame& frame,
                                   double sigma, bool withBerm, const DemState* particles,
                                   ExcavationStep& out) const {
  ToolLoad load;
  const double dx = grid.dx();
  const Eigen::Vector3d& e = tool.halfExtents;
  const double lead = sigma > 0.0 ? frame.front : frame.back;
  const double phi = degToRad(settings_.bekker.frictionAngleDeg);
  const double delta = degToRad(settings_.excavation.toolFrictionAngleDeg);
  const PassiveFailure mechanisms = settings_.excavation.passiveFailure;
  const double cohesion = settings_.bekker.cohesion;
  const double rhoLoose = settings_.material.looseDensity;
  const Eigen::Matrix3d& rot = tool.pose.linear();
  const Eigen::Vector3d centre = tool.pose.translation();
  const Eigen::Vector3d push3(sigma * frame.along.x(), sigma * frame.along.y(), 0.0);

  // Rake of the leading face: angle between the face and the horizontal, 90 deg when upright.
  const Eigen::Vector3d normal = sigma * rot.col(0);
  const double rake =
      std::clamp(std::atan2(normal.head<2>().dot(sigma * frame.along), normal.z()), kMinRake, kMaxRake);
  // The push zone: as far ahead as a pile leaning on the whole face at the repose angle reaches.
  const double zoneLength = std::max(dx, 2.0 * e.z() / std::tan(degToRad(settings_.material.reposeAngleDeg)));

  struct Strip {
    Eigen::Vector3d edge;     // m, world point of the cutting edge at the strip's middle
    double depth = 0.0;       // m, bank soil above the edge just ahead of it
    double gamma = 0.0;       // N/m^3, unit weight of that soil
    double berm = 0.0;        // kg, loose soil in the push zone ahead of the strip
    double bermHeight = 0.0;  // m, loose soil against the face
    double s = 0.0;           // m, the edge's coordinate along the push, from the frame's origin
    double surcharge = 0.0;   // kg, resting on the failure wedge's surface ahead of the strip
    double q = 0.0;           // Pa, weight per area of that
  };
  const int count = std::max(1, static_cast<int>(std::ceil(2.0 * e.y() / dx - 1e-9)));
  const double width = 2.0 * e.y() / count;
  std::vector<Strip> strips(static_cast<std::size_t>(count));
  auto bankAt = [&](int i, int j) { return std::min(bank_[grid.index(i, j)], grid.height(i, j)); };
  double weightTerm = 0.0, cohesionTerm = 0.0;
  for (int k = 0; k < count; ++k) {
    Strip& st = strips[static_cast<std::size_t>(k)];
    st.edge = tool.pose * Eigen::Vector3d(sigma * e.x(), -e.y() + (k + 0.5) * width, -e.z());
    st.s = (st.edge.head<2>() - frame.origin).dot(frame.along);
    const double across = (st.edge.head<2>() - frame.origin).dot(frame.across);
    // The bank is read in the berm row, the first row surely outside the (already cut) footprint.
    const Eigen::Vector2d ahead = frame.origin + (lead + sigma * dx) * frame.along + across * frame.across;
    int i = 0, j = 0;
    if (!grid.cellAt(ahead.x(), ahead.y(), i, j)) continue;
    const double bank = bankAt(i, j);
    // An edge below bedrock cuts only the soil above the bedrock.
    st.depth = std::max(0.0, bank - std::max(st.edge.z(), grid.bedrock(i, j)));
    st.gamma = grid.density(i, j) * kGravity;
    st.bermHeight = std::max(0.0, grid.height(i, j) - std::max(bank, st.edge.z()));
    weightTerm += st.gamma * width * st.depth * st.depth;
    cohesionTerm += cohesion * width * st.depth;
    out.cutDepth += st.depth / count;
  }

  // Loose soil ahead of each strip, above the bank and above the edge (soil below the edge is not
  // in the tool's way).
  const double tA = ((tool.pose * Eigen::Vector3d(sigma * e.x(), -e.y(), -e.z())).head<2>() - frame.origin)
                        .dot(frame.across);
  const double tB = ((tool.pose * Eigen::Vector3d(sigma * e.x(), e.y(), -e.z())).head<2>() - frame.origin)
                        .dot(frame.across);
  if (withBerm && std::fabs(tB - tA) > 1e-9) {
    Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector2d hi = -lo;
    for (double s : {lead, lead + sigma * zoneLength}) {
      for (double t : {tA, tB}) {
        const Eigen::Vector2d p = frame.origin + s * frame.along + t * frame.across;
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
    }
    const CellRect r = centresIn(grid, lo.x(), hi.x(), lo.y(), hi.y());
    for (int j = r.jMin; j <= r.jMax; ++j) {
      for (int i = r.iMin; i <= r.iMax; ++i) {
        const Eigen::Vector2d p = grid.cellCenter(i, j) - frame.origin;
        const double ahead = sigma * (p.dot(frame.along) - lead);
        const double tau = (p.dot(frame.across) - tA) / (tB - tA);
        if (!(ahead > 0.0 && ahead <= zoneLength && tau >= 0.0 && tau <= 1.0)) continue;
        Strip& st = strips[static_cast<std::size_t>(std::min(count - 1, static_cast<int>(tau * count)))];
        const double loose = rhoLoose * grid.cellArea() *
                             std::max(0.0, grid.height(i, j) - std::max(bankAt(i, j), st.edge.z()));
        st.berm += std::min(loose, grid.mass(i, j));
      }
    }
  }

  EarthmovingFactors nf = earthmovingFactors(rake, phi, delta, weightTerm, cohesionTerm, 0.0, mechanisms);
  if (particles != nullptr && std::fabs(tB - tA) > 1e-9 && nf.reach > 0.0) {
    // The surcharge (see the note in the header): what rests on each strip's failure surface, from
    // d cot(rake) behind its edge to d reach ahead, for the mechanism found without it.
    const double cotA = 1.0 / std::tan(rake), reach = nf.reach;
    double reachBack = 0.0, reachAhead = 0.0;
    for (const Strip& st : strips) {
      reachBack = std::max(reachBack, st.depth * std::max(0.0, cotA));
      reachAhead = std::max(reachAhead, st.depth * reach);
    }
    // Share of a body spread over [a - half, a + half] along the push that lies over strip st's surface.
    auto over = [&](const Strip& st, const Eigen::Vector2d& p, double half) {
      const double a = sigma * ((p - frame.origin).dot(frame.along) - st.s);
      const double lo = std::max(a - half, -st.depth * cotA), hi = std::min(a + half, st.depth * reach);
      return hi > lo ? (hi - lo) / (2.0 * half) : 0.0;
    };
    auto stripOf = [&](const Eigen::Vector2d& p) {
      const double tau = ((p - frame.origin).dot(frame.across) - tA) / (tB - tA);
      if (!(tau >= 0.0 && tau < 1.0)) return -1;
      return std::min(count - 1, static_cast<int>(tau * count));
    };
    const DemState& ps = *particles;
    for (std::size_t n = 0; n < ps.position.size(); ++n) {
      const Eigen::Vector2d p = ps.position[n].head<2>();
      const int k = stripOf(p);
      if (k < 0) continue;
      Strip& st = strips[static_cast<std::size_t>(k)];
      if (st.depth > 0.0 && ps.position[n].z() > st.edge.z())
        st.surcharge += ps.mass[n] * over(st, p, ps.radius[n]);
    }
    if (reachAhead > 0.0) {
      Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
      Eigen::Vector2d hi = -lo;
      for (const Strip& st : strips) {
        for (double a : {-reachBack - dx, reachAhead + dx}) {
          for (double t : {tA, tB}) {
            const Eigen::Vector2d p = frame.origin + (st.s + sigma * a) * frame.along + t * frame.across;
            lo = lo.cwiseMin(p);
            hi = hi.cwiseMax(p);
          }
        }
      }
      const CellRect r = centresIn(grid, lo.x(), hi.x(), lo.y(), hi.y());
      for (int j = r.jMin; j <= r.jMax; ++j) {
        for (int i = r.iMin; i <= r.iMax; ++i) {
          const Eigen::Vector2d p = grid.cellCenter(i, j);
          const int k = stripOf(p);
          if (k < 0) continue;
          Strip& st = strips[static_cast<std::size_t>(k)];
          if (!(st.depth > 0.0)) continue;
          const double loose = std::min(
              grid.mass(i, j), rhoLoose * grid.cellArea() * std::max(0.0, grid.height(i, j) - bankAt(i, j)));
          if (loose > 0.0) st.surcharge += loose * over(st, p, 0.5 * dx);
        }
      }
    }
    double surchargeTerm = 0.0;
    for (Strip& st : strips) {
      const double length = st.depth * (std::max(0.0, cotA) + reach);
      if (!(length > 0.0)) continue;
      st.q = st.surcharge * kGravity / (width * length);
      surchargeTerm += st.q * width * st.depth;
    }
    if (surchargeTerm > 0.0)
      nf = earthmovingFactors(rake, phi, delta, weightTerm, cohesionTerm, surchargeTerm, mechanisms);
  }
  const double mu = std::tan(phi);
  const Eigen::Vector3d cutDir =
      std::sin(rake + delta) * push3 + std::cos(rake + delta) * Eigen::Vector3d::UnitZ();
  const double vEps = settings_.excavation.pushSpeedEps;
  for (const Strip& st : strips) {
    out.bermMass += st.berm;
    const double vIn = push3.dot(tool.velocityAt(st.edge));
    const double scale = std::clamp(vIn / vEps, 0.0, 1.0);
    if (!(scale > 0.0)) continue;
    const double p = width * (st.gamma * st.depth * st.depth * nf.nGamma + cohesion * st.depth * nf.nC);
    if (p > 0.0) {
      // Triangular earth pressure: the cutting force acts a third of the way up the cut.
      const Eigen::Vector3d at = st.edge + Eigen::Vector3d(0.0, 0.0, st.depth / 3.0);
      const Eigen::Vector3d f = passive(-scale * p * cutDir, tool.velocityAt(at));
      load.force += f;
      load.torque += (at - centre).cross(f);
    }
    const double pq = width * st.q * st.depth * nf.nQ;
    if (pq > 0.0) {
      // A uniform surcharge loads the face uniformly: half way up the cut.
      const Eigen::Vector3d at = st.edge + Eigen::Vector3d(0.0, 0.0, st.depth / 2.0);
      const Eigen::Vector3d f = passive(-scale * pq * cutDir, tool.velocityAt(at));
      load.force += f;
      load.torque += (at - centre).cross(f);
    }
    if (st.berm > 0.0) {
      const Eigen::Vector3d at =
          st.edge + Eigen::Vector3d(0.0, 0.0, std::min(st.bermHeight, 2.0 * e.z()) / 3.0);
      const Eigen::Vector3d f = passive(-scale * mu * st.berm * kGravity * push3, tool.velocityAt(at));
      load.force += f;
      load.torque += (at - centre).cross(f);
    }
  }
  return load;
}

}  // namespace soil
