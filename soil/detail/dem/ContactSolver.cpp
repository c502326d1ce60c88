#include "soil/detail/dem/ContactSolver.h"

#include <algorithm>
#include <cmath>
#include <type_traits>

namespace soil {

namespace {

using Eigen::Vector3d;

// Projects v onto the disk |v| <= limit.
[[gnu::always_inline]] inline void projectDisk(Vector3d& v, double limit) {
  const double sq = v.squaredNorm();
  if (sq > limit * limit) v *= limit / std::sqrt(sq);
}

[[gnu::always_inline]] inline Vector3d inPlane(const Vector3d& v, const Vector3d& n) {
  return v - n * n.dot(v);
}

// Projects a rolling-and-twisting impulse: its part in the plane onto the disk of radius
// rolling, its part along n onto [-twisting, twisting].
[[gnu::always_inline]] inline void projectRolling(Vector3d& q, const Vector3d& n, double rolling,
                                                  double twisting) {
  const double along = n.dot(q);
  Vector3d plane = q - n * along;
  projectDisk(plane, rolling);
  q = plane + n * std::clamp(along, -twisting, twisting);
}

// Slip velocity of a's contact point against the other side's, in the contact plane (see the
// layout note in ContactSolver.h: the point is x_a - l_a n, so w x r_a = l_a n x w).
[[gnu::always_inline]] inline Vector3d slip(const ContactRows& r, const SolverBody& a, const SolverBody* b,
                                            const BoundaryMotion* m) {
  Vector3d u = a.v, lw = r.la * a.w;
  if (b) {
    u -= b->v;
    lw -= r.lb * b->w;
  } else if (m) {
    u -= m->v;
  }
  return inPlane(u + r.n.cross(lw), r.n);
}

// Applies a friction impulse P and a rolling impulse L (both in the plane) to a (and, reversed, b).
[[gnu::always_inline]] inline void applyTangent(const ContactRows& r, SolverBody& a, SolverBody* b,
                                                const Vector3d& p, const Vector3d& l) {
  const Vector3d np = r.n.cross(p);
  a.v += a.invMass * p;
  a.w += a.invInertia * (l - r.la * np);
  if (b) {
    b->v -= b->invMass * p;
    b->w -= b->invInertia * (l - r.lb * np);
  }
}

[[gnu::always_inline]] inline void applyNormal(const ContactRows& r, SolverBody& a, SolverBody* b,
                                               double impulse) {
  a.v += (a.invMass * impulse) * r.n;
  if (b) b->v -= (b->invMass * impulse) * r.n;
}

}  // namespace

void prepareRows(const std::vector<Contact>& contacts, const std::vector<ToolShape>& tools, double h,
                 const DemSettings& settings, const DemState& state, SolverScratch& scratch) {
  const double ups = 1.0 / (1.0 + 4.0 * settings.damping);
  const auto& x = state.position;
  const auto& im = state.inverseMass;
  const auto& ii = state.inverseInertia;
  const std::size_t n = x.size();

  // Bodies: start-of-step velocities (the rows' right sides use them), gravity added after.
  auto& bodies = scratch.bodies;
  bodies.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    bodies[i] = SolverBody{state.velocity[i], im[i], state.angularVelocity[i], ii[i]};

  auto& rows = scratch.rows;
  auto& motions = scratch.motions;
  rows.resize(contacts.size());
  scratch.impulses.assign(contacts.size(), RowImpulse{});
  scratch.others.resize(contacts.size());
  motions.clear();
  for (std::size_t k = 0; k < contacts.size(); ++k) {
    const Contact& c = contacts[k];
    ContactRows& r = rows[k];
    r.a = c.a;
    r.b = c.b;
    scratch.others[k] = static_cast<std::uint32_t>(c.key);
    r.n = c.normal;
    // Lever arms along the normal; a contact point off the normal line (a centre below a grid
    // edge) keeps only its normal component, so a normal force never spins a sphere.
    r.la = -r.n.dot(c.point - x[c.a]);
    const SolverBody& a = bodies[c.a];
    double kN = a.invMass, kT = a.invMass + a.invInertia * r.la * r.la, kR = a.invInertia;
    Vector3d rel = a.v + r.n.cross(r.la * a.w);
    double boundaryNormalSpeed = 0.0;
    if (c.b >= 0) {
      const SolverBody& b = bodies[c.b];
      r.lb = -r.n.dot(c.point - x[c.b]);
      kN += b.invMass;
      kT += b.invMass + b.invInertia * r.lb * r.lb;
      kR += b.invInertia;
      rel -= b.v + r.n.cross(r.lb * b.w);
    } else {
      r.lb = 0.0;
      if (c.tool >= 0) {
        BoundaryMotion m;
        m.v = tools[c.tool].velocityAt(c.point);
        m.w = tools[c.tool].angularVelocity;
        m.normalSpeed = r.n.dot(m.v);
        m.tool = c.tool;
        r.b = -2 - static_cast<int>(motions.size());
        motions.push_back(m);
        rel -= m.v;
        boundaryNormalSpeed = m.normalSpeed;
      }
    }
    const double gv = r.n.dot(rel);  // separation speed at the start of the step
    if (c.overlap > 0.0) {
      // Compliance at the overlap the step is heading for (see the header): a closing contact
      // gets min(delta + u h, delta_reach), a resting or opening one its current overlap.
      // delta_reach needs two pow calls; it is computed only where it can be the smaller, i.e.
      // where delta_reach^(5/2) < (delta + u h)^(5/2) (both sides by sqrt).
      const double u = std::max(0.0, -gv);
      const double ahead = c.overlap + u * h;
      double target = ahead;
      if (u > 0.0) {
        const double reach52 =
            c.overlap * c.overlap * std::sqrt(c.overlap) + 1.25 * u * u / (kN * c.stiffness);
        if (reach52 < ahead * ahead * std::sqrt(ahead)) target = std::pow(reach52, 0.4);
      }
      target = std::max(settings.overlapFloor, target);
      const double epsD = 0.8 / (c.stiffness * std::sqrt(target));
      const double sigma = 4.0 * epsD * ups / (h * h);
      r.massN = 1.0 / (kN + sigma);
      r.sigmaOrHertz = sigma;
      r.rhsN = (4.0 / h) * ups * 0.8 * c.overlap + ups * gv + boundaryNormalSpeed;
      r.gap = -1.0;
    } else {
      // Speculative: backward Euler on the Hertz force, solved per sweep (header).
      r.massN = 1.0 / kN;
      r.sigmaOrHertz = h * c.stiffness;
      r.rhsN = boundaryNormalSpeed;
      r.gap = -c.overlap;
    }
    r.massT = 1.0 / kT;
    r.massR = 1.0 / kR;
    r.rollingLimit = c.rollingResistance * c.radiusStar;
    r.mu = c.friction;
    // Torsional friction of a Hertz contact sliding over its whole area (Lubkin 1951): torque
    // (3 pi / 16) mu a F_n, contact radius a = sqrt(R* delta).
    r.twistLimit = settings.twistingFriction && c.overlap > 0.0
                       ? (3.0 * M_PI / 16.0) * c.friction * std::sqrt(c.radiusStar * c.overlap)
                       : 0.0;
  }

  const Vector3d g(0.0, 0.0, -settings.gravity * h);
  for (SolverBody& b : bodies) b.v += g;

  if (!settings.warmStart) return;
  const auto& cache = state.warmStart;
  std::size_t q = 0;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const ContactRows& r = rows[k];
    const std::uint64_t key = (static_cast<std::uint64_t>(state.id[r.a]) << 32) | scratch.others[k];
    while (q < cache.size() && cache[q].key < key) ++q;
    if (q == cache.size()) break;
    if (cache[q].key != key) continue;
    const auto& c = cache[q];
    RowImpulse& p = scratch.impulses[k];
    p.n = std::max(0.0, c.normal);
    p.t = inPlane(c.tangent, r.n);
    projectDisk(p.t, r.mu * p.n);
    if (r.twistLimit > 0.0) {
      p.r = c.rolling;
      projectRolling(p.r, r.n, r.rollingLimit * p.n, r.twistLimit * p.n);
    } else {
      p.r = inPlane(c.rolling, r.n);
      projectDisk(p.r, r.rollingLimit * p.n);
    }
    SolverBody* b = r.b >= 0 ? &bodies[r.b] : nullptr;
    applyNormal(r, bodies[r.a], b, p.n);
    applyTangent(r, bodies[r.a], b, p.t, p.r);
  }
}

SolveResult solveRows(SolverScratch& scratch, double h, const DemSettings& settings, DemState& state) {
  const auto& rows = scratch.rows;
  auto& impulses = scratch.impulses;
  auto& bodies = scratch.bodies;
  const auto& motions = scratch.motions;
  const bool cg = settings.solver == DemSolver::NonsmoothCG;
  double stepNorm = 0.0, stepNormPrev = 0.0;  // nonsmooth CG: |s_k|^2 of this and the last sweep
  SolveResult result;
  const std::ptrdiff_t n = static_cast<std::ptrdiff_t>(rows.size());
  if (cg) {
    scratch.step.resize(rows.size());
    scratch.direction.resize(rows.size());
  }
  scratch.residuals.clear();
  // withCg (std::true_type or std::false_type) keeps the CG's bookkeeping out of plain PGS;
  // withPair (std::true_type for a row between two particles) compiles the pair's rows, the
  // most, without the tests for a boundary.
  auto solveContact = [&](std::ptrdiff_t k, double& residual, auto withCg, auto withPair)
      __attribute__((always_inline)) {
    constexpr bool cgOn = decltype(withCg)::value;
    constexpr bool pair = decltype(withPair)::value;
    const ContactRows& r = rows[k];
    RowImpulse& p = impulses[k];
    SolverBody& a = bodies[r.a];
    SolverBody* b = pair ? &bodies[r.b] : nullptr;
    const BoundaryMotion* m = !pair && r.b < -1 ? &motions[-2 - r.b] : nullptr;
    double jv = r.n.dot(a.v);
    if (b) jv -= r.n.dot(b->v);
    double lambdaN;
    if (r.gap < 0.0) {
      lambdaN = std::max(0.0, p.n + (r.rhsN - jv - r.sigmaOrHertz * p.n) * r.massN);
    } else {
      // Overlap at the end of the step without this row's impulse; then the root x of
      // x + h^2 K k_n x^(3/2) = delta0 (K = G M^-1 G^T = 1 / massN) is the end overlap with it.
      const double hertzImpulse = r.sigmaOrHertz;
      const double free = jv - p.n / r.massN - r.rhsN;
      const double delta0 = -r.gap - h * free;
      lambdaN = 0.0;
      if (delta0 > 0.0) {
        const double c = h * hertzImpulse / r.massN;
        // Start above the root: the smaller of delta0 and (delta0 / c)^(2/3).
        double x = std::min(delta0, std::cbrt((delta0 / c) * (delta0 / c)));
        for (int i = 0; i < 6; ++i) {
          const double sq = std::sqrt(x);
          x -= (x + c * x * sq - delta0) / (1.0 + 1.5 * c * sq);
        }
        lambdaN = hertzImpulse * x * std::sqrt(std::max(x, 0.0));
      }
    }
    const double dN = lambdaN - p.n;
    if (dN != 0.0) {
      p.n = lambdaN;
      applyNormal(r, a, b, dN);
      residual = std::max(residual, std::abs(dN) / r.massN);
    }

    // Friction and rolling: block solves in the plane (decoupled rows of equal mass), each
    // projected on its disk, from the velocities after the normal update. Without a normal
    // impulse both disks are points: the impulses go to zero whatever the slip.
    if (!(lambdaN > 0.0)) {
      if constexpr (cgOn) {
        scratch.step[k] = RowImpulse{dN, -p.t, -p.r};
        stepNorm += dN * dN / r.massN + p.t.squaredNorm() / r.massT + p.r.squaredNorm() / r.massR;
      }
      if (p.t.squaredNorm() > 0.0 || p.r.squaredNorm() > 0.0) {
        applyTangent(r, a, b, -p.t, -p.r);
        p.t.setZero();
        p.r.setZero();
      }
      return;
    }
    Vector3d t = p.t - r.massT * slip(r, a, b, m);
    projectDisk(t, r.mu * lambdaN);
    const Vector3d dT = t - p.t;
    applyTangent(r, a, b, dT, Vector3d::Zero());
    p.t = t;
    Vector3d spin = a.w;
    if (b)
      spin -= b->w;
    else if (m)
      spin -= m->w;
    // Rolling (in the plane) and twisting (along n) rows share the effective mass 1 / (I_a^-1 + I_b^-1).
    Vector3d q;
    if (r.twistLimit > 0.0) {
      q = p.r - r.massR * spin;
      projectRolling(q, r.n, r.rollingLimit * lambdaN, r.twistLimit * lambdaN);
    } else {
      q = p.r - r.massR * inPlane(spin, r.n);
      projectDisk(q, r.rollingLimit * lambdaN);
    }
    const Vector3d dR = q - p.r;
    a.w += a.invInertia * dR;
    if (b) b->w -= b->invInertia * dR;
    p.r = q;
    if constexpr (cgOn) {
      scratch.step[k] = RowImpulse{dN, dT, dR};
      stepNorm += dN * dN / r.massN + dT.squaredNorm() / r.massT + dR.squaredNorm() / r.massR;
    }
  };
  // Nonsmooth CG: moves every row by beta times its direction, projected, and the bodies with it.
  auto accelerate = [&](int it) {
    double beta = it > 0 && stepNormPrev > 0.0 ? stepNorm / stepNormPrev : 0.0;
    stepNormPrev = stepNorm;
    stepNorm = 0.0;
    if (beta > 1.0) {
      beta = 0.0;
      ++result.restarts;
    }
    if (beta == 0.0) {
      std::copy(scratch.step.begin(), scratch.step.end(), scratch.direction.begin());
      return;
    }
    for (std::ptrdiff_t k = 0; k < n; ++k) {
      const ContactRows& r = rows[k];
      RowImpulse& x = impulses[k];
      RowImpulse& p = scratch.direction[k];
      const RowImpulse& d = scratch.step[k];
      p.n *= beta;
      p.t *= beta;
      p.r *= beta;
      const double lambdaN = std::max(0.0, x.n + p.n);
      Vector3d t = x.t + p.t;
      projectDisk(t, r.mu * lambdaN);
      Vector3d q = x.r + p.r;
      if (r.twistLimit > 0.0)
        projectRolling(q, r.n, r.rollingLimit * lambdaN, r.twistLimit * lambdaN);
      else
        projectDisk(q, r.rollingLimit * lambdaN);
      SolverBody* b = r.b >= 0 ? &bodies[r.b] : nullptr;
      applyNormal(r, bodies[r.a], b, lambdaN - x.n);
      applyTangent(r, bodies[r.a], b, t - x.t, q - x.r);
      x.n = lambdaN;
      x.t = t;
      x.r = q;
      p.n += d.n;
      p.t += d.t;
      p.r += d.r;
    }
  };
  for (int it = 0; it < settings.iterations; ++it) {
    double residual = 0.0;
    auto sweep = [&](auto withCg) {
      const bool ascending = settings.sweepOrder == DemSweepOrder::Ascending ||
                             (settings.sweepOrder == DemSweepOrder::Alternating && it % 2 == 0);
      auto one = [&](std::ptrdiff_t k) __attribute__((always_inline)) {
        if (rows[k].b >= 0)
          solveContact(k, residual, withCg, std::true_type{});
        else
          solveContact(k, residual, withCg, std::false_type{});
      };
      if (ascending) {
        for (std::ptrdiff_t k = 0; k < n; ++k) one(k);
      } else {
        for (std::ptrdiff_t k = n - 1; k >= 0; --k) one(k);
      }
    };
    if (cg)
      sweep(std::true_type{});
    else
      sweep(std::false_type{});
    result.residual = residual;
    result.iterations = it + 1;
    if (scratch.recordResiduals) scratch.residuals.push_back(residual);
    if (settings.residualTolerance > 0.0 && residual < settings.residualTolerance) break;
    if (cg && it + 1 < settings.iterations) accelerate(it);
  }

  for (std::size_t i = 0; i < bodies.size(); ++i) {
    state.velocity[i] = bodies[i].v;
    state.angularVelocity[i] = bodies[i].w;
  }
  auto& cache = state.warmStart;
  cache.clear();
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const RowImpulse& p = impulses[k];
    if (!(p.n > 0.0)) continue;
    DemState::CachedImpulse c;
    c.key = (static_cast<std::uint64_t>(state.id[rows[k].a]) << 32) | scratch.others[k];
    c.normal = p.n;
    c.tangent = p.t;
    c.rolling = p.r;
    cache.push_back(c);
  }
  return result;
}

}  // namespace soil
