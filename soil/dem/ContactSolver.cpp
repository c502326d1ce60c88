#include "soil/dem/ContactSolver.h"

#include <algorithm>
#include <cmath>

namespace soil {

namespace {

using Eigen::Vector3d;

struct Velocities {
  std::vector<Vector3d>& v;
  std::vector<Vector3d>& w;
  const std::vector<double>& invMass;
  const std::vector<double>& invInertia;

  double linear(const ContactRows& r, const Vector3d& dir, const Vector3d& ja,
                const Vector3d& jb) const {
    double s = dir.dot(v[r.a]) + ja.dot(w[r.a]);
    if (r.b >= 0) s -= dir.dot(v[r.b]) + jb.dot(w[r.b]);
    return s;
  }
  void applyLinear(const ContactRows& r, const Vector3d& dir, const Vector3d& ja,
                   const Vector3d& jb, double impulse) {
    v[r.a] += (invMass[r.a] * impulse) * dir;
    w[r.a] += (invInertia[r.a] * impulse) * ja;
    if (r.b >= 0) {
      v[r.b] -= (invMass[r.b] * impulse) * dir;
      w[r.b] -= (invInertia[r.b] * impulse) * jb;
    }
  }
  double angular(const ContactRows& r, const Vector3d& dir) const {
    double s = dir.dot(w[r.a]);
    if (r.b >= 0) s -= dir.dot(w[r.b]);
    return s;
  }
  void applyAngular(const ContactRows& r, const Vector3d& dir, double impulse) {
    w[r.a] += (invInertia[r.a] * impulse) * dir;
    if (r.b >= 0) w[r.b] -= (invInertia[r.b] * impulse) * dir;
  }
};

// Projects (x, y) onto the disk of radius limit.
void projectDisk(double& x, double& y, double limit) {
  const double sq = x * x + y * y;
  if (sq > limit * limit) {
    const double s = limit / std::sqrt(sq);
    x *= s;
    y *= s;
  }
}

}  // namespace

void prepareRows(const std::vector<Contact>& contacts, const std::vector<ToolShape>& tools,
                 double h, const DemSettings& settings, DemState& state,
                 std::vector<ContactRows>& rows) {
  const double ups = 1.0 / (1.0 + 4.0 * settings.damping);
  const auto& x = state.position;
  const auto& v = state.velocity;
  const auto& w = state.angularVelocity;
  const auto& im = state.inverseMass;
  const auto& ii = state.inverseInertia;
  rows.resize(contacts.size());
  for (std::size_t k = 0; k < contacts.size(); ++k) {
    const Contact& c = contacts[k];
    ContactRows& r = rows[k];
    r.a = c.a;
    r.b = c.b;
    r.tool = c.tool;
    r.key = c.key;
    r.point = c.point;
    r.n = c.normal;
    r.t1 = c.normal.unitOrthogonal();
    r.t2 = c.normal.cross(r.t1);
    const Vector3d ra = c.point - x[c.a];
    r.raN = ra.cross(r.n);
    r.raT1 = ra.cross(r.t1);
    r.raT2 = ra.cross(r.t2);
    double kN = im[c.a] + ii[c.a] * r.raN.squaredNorm();
    double kT1 = im[c.a] + ii[c.a] * r.raT1.squaredNorm();
    double kT2 = im[c.a] + ii[c.a] * r.raT2.squaredNorm();
    double kR = ii[c.a];
    Vector3d relV = v[c.a] + w[c.a].cross(ra);
    Vector3d otherV = Vector3d::Zero(), otherW = Vector3d::Zero();
    if (c.b >= 0) {
      const Vector3d rb = c.point - x[c.b];
      r.rbN = rb.cross(r.n);
      r.rbT1 = rb.cross(r.t1);
      r.rbT2 = rb.cross(r.t2);
      kN += im[c.b] + ii[c.b] * r.rbN.squaredNorm();
      kT1 += im[c.b] + ii[c.b] * r.rbT1.squaredNorm();
      kT2 += im[c.b] + ii[c.b] * r.rbT2.squaredNorm();
      kR += ii[c.b];
      relV -= v[c.b] + w[c.b].cross(rb);
    } else {
      r.rbN = r.rbT1 = r.rbT2 = Vector3d::Zero();
      if (c.tool >= 0) {
        otherV = tools[c.tool].velocityAt(c.point);
        otherW = tools[c.tool].angularVelocity;
      }
    }
    relV -= otherV;
    const double gv = r.n.dot(relV);  // separation speed at the start of the step
    r.speculativeGap = -1.0;
    if (c.overlap > 0.0) {
      // Compliance at the overlap the step is heading for (see the header): a closing contact
      // gets min(delta + u h, delta_reach), a resting or opening one its current overlap.
      const double u = std::max(0.0, -gv);
      const double reach = std::pow(std::pow(c.overlap, 2.5) + 1.25 * u * u / (kN * c.stiffness), 0.4);
      const double target = std::max(settings.overlapFloor, std::min(c.overlap - gv * h, reach));
      const double epsD = 0.8 / (c.stiffness * std::sqrt(target));
      r.sigma = 4.0 * epsD * ups / (h * h);
      r.rhsN = (4.0 / h) * ups * 0.8 * c.overlap + ups * gv;
    } else {
      // Speculative: backward Euler on the Hertz force, solved per sweep (header).
      r.sigma = 0.0;
      r.rhsN = 0.0;
      r.speculativeGap = -c.overlap;
      r.hertzImpulse = h * c.stiffness;
      r.h = h;
    }
    r.rhsNormalBoundary = r.n.dot(otherV);
    r.rhsN += r.rhsNormalBoundary;
    r.inverseMassN = kN;
    r.massN = 1.0 / (kN + r.sigma);
    r.massT1 = 1.0 / kT1;
    r.massT2 = 1.0 / kT2;
    r.massR = 1.0 / kR;
    r.rhsT1 = r.t1.dot(otherV);
    r.rhsT2 = r.t2.dot(otherV);
    r.rhsR1 = r.t1.dot(otherW);
    r.rhsR2 = r.t2.dot(otherW);
    r.frictionLimit = settings.friction;
    r.rollingLimit = settings.rollingResistance * c.radiusStar;
    r.lambdaN = r.lambdaT1 = r.lambdaT2 = r.lambdaR1 = r.lambdaR2 = 0.0;
  }

  const Eigen::Vector3d g(0.0, 0.0, -settings.gravity * h);
  for (std::size_t i = 0; i < state.velocity.size(); ++i) state.velocity[i] += g;

  if (!settings.warmStart) return;
  Velocities vel{state.velocity, state.angularVelocity, im, ii};
  const auto& cache = state.warmStart;
  std::size_t q = 0;
  for (ContactRows& r : rows) {
    while (q < cache.size() && cache[q].key < r.key) ++q;
    if (q == cache.size()) break;
    if (cache[q].key != r.key) continue;
    const auto& c = cache[q];
    r.lambdaN = std::max(0.0, c.normal);
    r.lambdaT1 = r.t1.dot(c.tangent);
    r.lambdaT2 = r.t2.dot(c.tangent);
    projectDisk(r.lambdaT1, r.lambdaT2, r.frictionLimit * r.lambdaN);
    r.lambdaR1 = r.t1.dot(c.rolling);
    r.lambdaR2 = r.t2.dot(c.rolling);
    projectDisk(r.lambdaR1, r.lambdaR2, r.rollingLimit * r.lambdaN);
    vel.applyLinear(r, r.n, r.raN, r.rbN, r.lambdaN);
    vel.applyLinear(r, r.t1, r.raT1, r.rbT1, r.lambdaT1);
    vel.applyLinear(r, r.t2, r.raT2, r.rbT2, r.lambdaT2);
    vel.applyAngular(r, r.t1, r.lambdaR1);
    vel.applyAngular(r, r.t2, r.lambdaR2);
  }
}

SolveResult solveRows(std::vector<ContactRows>& rows, const DemSettings& settings,
                      DemState& state) {
  Velocities vel{state.velocity, state.angularVelocity, state.inverseMass, state.inverseInertia};
  SolveResult result;
  const std::ptrdiff_t n = static_cast<std::ptrdiff_t>(rows.size());
  auto solveContact = [&vel](ContactRows& r, double& residual) {
    const double jv = vel.linear(r, r.n, r.raN, r.rbN);
    double lambdaN;
    if (r.speculativeGap < 0.0) {
      lambdaN = std::max(0.0, r.lambdaN + (r.rhsN - jv - r.sigma * r.lambdaN) * r.massN);
    } else {
      // Overlap at the end of the step without this row's impulse; then the root x of
      // x + h^2 K k_n x^(3/2) = delta0 (K = G M^-1 G^T) is the end overlap with it.
      const double free = jv - r.inverseMassN * r.lambdaN - r.rhsNormalBoundary;
      const double delta0 = -r.speculativeGap - r.h * free;
      lambdaN = 0.0;
      if (delta0 > 0.0) {
        const double c = r.h * r.inverseMassN * r.hertzImpulse;
        double x = std::min(delta0, std::pow(delta0 / c, 2.0 / 3.0));
        for (int k = 0; k < 6; ++k) {
          const double sq = std::sqrt(x);
          x -= (x + c * x * sq - delta0) / (1.0 + 1.5 * c * sq);
        }
        lambdaN = r.hertzImpulse * x * std::sqrt(std::max(x, 0.0));
      }
    }
    const double dN = lambdaN - r.lambdaN;
    r.lambdaN = lambdaN;
    vel.applyLinear(r, r.n, r.raN, r.rbN, dN);
    residual = std::max(residual, std::abs(dN) * (r.inverseMassN + r.sigma));

    double t1 = r.lambdaT1 + (r.rhsT1 - vel.linear(r, r.t1, r.raT1, r.rbT1)) * r.massT1;
    double t2 = r.lambdaT2 + (r.rhsT2 - vel.linear(r, r.t2, r.raT2, r.rbT2)) * r.massT2;
    projectDisk(t1, t2, r.frictionLimit * lambdaN);
    vel.applyLinear(r, r.t1, r.raT1, r.rbT1, t1 - r.lambdaT1);
    vel.applyLinear(r, r.t2, r.raT2, r.rbT2, t2 - r.lambdaT2);
    r.lambdaT1 = t1;
    r.lambdaT2 = t2;

    double q1 = r.lambdaR1 + (r.rhsR1 - vel.angular(r, r.t1)) * r.massR;
    double q2 = r.lambdaR2 + (r.rhsR2 - vel.angular(r, r.t2)) * r.massR;
    projectDisk(q1, q2, r.rollingLimit * lambdaN);
    vel.applyAngular(r, r.t1, q1 - r.lambdaR1);
    vel.applyAngular(r, r.t2, q2 - r.lambdaR2);
    r.lambdaR1 = q1;
    r.lambdaR2 = q2;
  };
  for (int it = 0; it < settings.iterations; ++it) {
    double residual = 0.0;
    if (it % 2 == 0) {
      for (std::ptrdiff_t k = 0; k < n; ++k) solveContact(rows[k], residual);
    } else {
      for (std::ptrdiff_t k = n - 1; k >= 0; --k) solveContact(rows[k], residual);
    }
    result.residual = residual;
    result.iterations = it + 1;
    if (settings.residualTolerance > 0.0 && residual < settings.residualTolerance) break;
  }

  auto& cache = state.warmStart;
  cache.clear();
  for (const ContactRows& r : rows) {
    if (!(r.lambdaN > 0.0)) continue;
    DemState::CachedImpulse c;
    c.key = r.key;
    c.normal = r.lambdaN;
    c.tangent = r.t1 * r.lambdaT1 + r.t2 * r.lambdaT2;
    c.rolling = r.t1 * r.lambdaR1 + r.t2 * r.lambdaR2;
    cache.push_back(c);
  }
  return result;
}

}  // namespace soil
