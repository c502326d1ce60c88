#include "soil/detail/dem/DemWorld.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "soil/detail/Constants.h"
#include "soil/detail/Hash.h"
#include "soil/detail/dem/ContactSolver.h"
#include "soil/detail/dem/Narrowphase.h"

namespace soil {

Wall Wall::plane(const Eigen::Vector3d& point, const Eigen::Vector3d& normal) {
  Wall w;
  w.kind = WallKind::Plane;
  w.center = point;
  w.axis = normal.normalized();
  return w;
}

Wall Wall::box(const Eigen::Vector3d& center, const Eigen::Vector3d& halfExtents, bool containsParticles,
               const Eigen::Matrix3d& rotation) {
  Wall w;
  w.kind = WallKind::Box;
  w.center = center;
  w.halfExtents = halfExtents;
  w.containsParticles = containsParticles;
  w.rotation = rotation;
  return w;
}

Wall Wall::cylinder(const Eigen::Vector3d& center, const Eigen::Vector3d& axis, double radius,
                    double halfHeight, bool containsParticles) {
  Wall w;
  w.kind = WallKind::Cylinder;
  w.center = center;
  w.axis = axis.normalized();
  w.radius = radius;
  w.halfHeight = halfHeight;
  w.containsParticles = containsParticles;
  return w;
}

DemWorld::DemWorld(const DemSettings& settings) : settings_(settings) {
  const std::string problem = validate(settings);
  if (!problem.empty()) throw std::invalid_argument("DemSettings: " + problem);
}

int DemWorld::addParticle(const Eigen::Vector3d& position, double radius, double mass,
                          const Eigen::Vector3d& velocity, const Eigen::Vector3d& angularVelocity) {
  if (!(radius > 0.0 && std::isfinite(radius)) || !(mass > 0.0 && std::isfinite(mass)) ||
      !position.allFinite() || !velocity.allFinite() || !angularVelocity.allFinite())
    throw std::invalid_argument("DemWorld::addParticle: needs radius > 0, mass > 0, finite state");
  DemState& s = state_;
  s.position.push_back(position);
  s.velocity.push_back(velocity);
  s.angularVelocity.push_back(angularVelocity);
  s.radius.push_back(radius);
  s.mass.push_back(mass);
  s.inverseMass.push_back(1.0 / mass);
  s.inverseInertia.push_back(1.0 / (0.4 * mass * radius * radius));
  s.id.push_back(s.nextId++);
  return particleCount() - 1;
}

int DemWorld::addParticleOfDensity(const Eigen::Vector3d& position, double radius) {
  const double mass = settings_.particleDensity * 4.0 / 3.0 * kPi * radius * radius * radius;
  return addParticle(position, radius, mass);
}

double DemWorld::removeParticles(std::vector<int> indices) {
  std::sort(indices.begin(), indices.end());
  DemState& s = state_;
  double removed = 0.0;
  std::size_t next = 0, out = 0;
  for (std::size_t i = 0; i < s.position.size(); ++i) {
    if (next < indices.size() && indices[next] == static_cast<int>(i)) {
      removed += s.mass[i];
      ++next;
      continue;
    }
    s.position[out] = s.position[i];
    s.velocity[out] = s.velocity[i];
    s.angularVelocity[out] = s.angularVelocity[i];
    s.radius[out] = s.radius[i];
    s.mass[out] = s.mass[i];
    s.inverseMass[out] = s.inverseMass[i];
    s.inverseInertia[out] = s.inverseInertia[i];
    s.id[out] = s.id[i];
    ++out;
  }
  s.position.resize(out);
  s.velocity.resize(out);
  s.angularVelocity.resize(out);
  s.radius.resize(out);
  s.mass.resize(out);
  s.inverseMass.resize(out);
  s.inverseInertia.resize(out);
  s.id.resize(out);
  return removed;
}

int DemWorld::addWall(const Wall& wall) {
  const struct {
    const Parameter& p;
    const std::optional<double>& v;
  } material[] = {{params::kContactFriction, wall.friction},
                  {params::kRollingResistance, wall.rollingResistance},
                  {params::kParticleYoungModulus, wall.youngModulus},
                  {params::kParticlePoissonRatio, wall.poissonRatio}};
  for (const auto& f : material)
    if (f.v)
      if (std::string problem = check(f.p, *f.v, "particles.wall"); !problem.empty())
        throw std::invalid_argument("DemWorld::addWall: " + problem);
  walls_.push_back(wall);
  state_.wallActive.push_back(state_.time < wall.removeTime ? 1 : 0);
  return static_cast<int>(walls_.size()) - 1;
}

void DemWorld::setTools(std::vector<ToolShape> tools) {
  tools_ = std::move(tools);
  toolLoads_.assign(tools_.size(), ToolLoad{});
}

DemStepStats DemWorld::step(double h, const HeightGrid* grid) {
  if (!(h > 0.0 && std::isfinite(h))) throw std::invalid_argument("DemWorld::step: h must be > 0");
  const int n = settings_.substeps;
  if (n == 1) return substep(h, grid);
  // Substeps of h / n: the tools move on along their velocity between them, and their loads are
  // the mean over the step (the impulses' sum over h).
  const double hs = h / n;
  const std::vector<ToolShape> start = tools_;
  std::vector<ToolLoad> loads(tools_.size());
  DemStepStats total;
  for (int k = 0; k < n; ++k) {
    for (std::size_t t = 0; t < tools_.size(); ++t) {
      const ToolShape& s0 = start[t];
      const double elapsed = k * hs;
      const double turn = s0.angularVelocity.norm() * elapsed;
      Eigen::Isometry3d pose = s0.pose;
      if (turn > 0.0)
        pose.linear() = Eigen::AngleAxisd(turn, s0.angularVelocity.normalized()) * s0.pose.linear();
      pose.translation() = s0.pose.translation() + elapsed * s0.linearVelocity;
      tools_[t].pose = pose;
    }
    const DemStepStats one = substep(hs, grid);
    total.maxOverlapRatio = std::max(total.maxOverlapRatio, one.maxOverlapRatio);
    total.iterations += one.iterations;
    total.residual = one.residual;
    total.contacts = one.contacts;
    total.kineticEnergy = one.kineticEnergy;
    for (std::size_t t = 0; t < loads.size(); ++t) {
      loads[t].force += toolLoads_[t].force / n;
      loads[t].torque += toolLoads_[t].torque / n;
    }
  }
  tools_ = start;
  toolLoads_ = std::move(loads);
  return total;
}

DemStepStats DemWorld::substep(double h, const HeightGrid* grid) {
  DemState& s = state_;
  DemStepStats stats;

  // Walls whose time has come.
  for (std::size_t k = 0; k < walls_.size(); ++k)
    if (s.wallActive[k] && s.time >= walls_[k].removeTime) s.wallActive[k] = 0;

  // Broadphase and narrowphase with margins covering what can close within this step.
  // The fastest speed a particle can reach within the step: gravity acts before the solve.
  double vMax = 0.0;
  for (const auto& v : s.velocity) vMax = std::max(vMax, v.norm());
  vMax += std::abs(settings_.gravity) * h;
  ContactMargins margins;
  margins.particle = 2.0 * vMax * h + settings_.skin;
  margins.boundary = vMax * h + settings_.skin;
  for (const ToolShape& t : tools_) {
    const double toolSpeed = t.linearVelocity.norm() + t.angularVelocity.norm() * t.halfExtents.norm();
    margins.tool.push_back((vMax + toolSpeed) * h + settings_.skin);
  }
  broadphase_.findPairs(s.position, s.radius, margins.particle, pairs_);
  buildContacts(s, settings_, walls_, tools_, grid, pairs_, margins, contacts_);
  for (const Contact& c : contacts_)
    stats.maxOverlapRatio = std::max(stats.maxOverlapRatio, c.overlap / c.diameter);

  // Rows, warm start, solve.
  prepareRows(contacts_, tools_, h, settings_, s, solver_);
  const SolveResult solved = solveRows(solver_, h, settings_, s);
  stats.residual = solved.residual;
  stats.iterations = solved.iterations;
  stats.contacts = static_cast<int>(solver_.rows.size());

  // Reactions on the tools (at the start-of-step contact points): the impulses on the
  // particles, reversed, divided by h.
  toolLoads_.assign(tools_.size(), ToolLoad{});
  for (std::size_t k = 0; k < solver_.rows.size(); ++k) {
    const ContactRows& r = solver_.rows[k];
    const int motion = motionOf(r);
    if (motion < 0) continue;
    const int tool = solver_.motions[motion].tool;
    const RowImpulse& impulse = solver_.impulses[k];
    const Eigen::Vector3d p = r.n * impulse.n + impulse.t;
    const Eigen::Vector3d point = s.position[r.a] - r.la * r.n;
    ToolLoad& load = toolLoads_[tool];
    load.force -= p / h;
    load.torque -= ((point - tools_[tool].pose.translation()).cross(p) + impulse.r) / h;
  }

  // Integrate (symplectic Euler: positions move with the solved velocities).
  for (std::size_t i = 0; i < s.position.size(); ++i) s.position[i] += h * s.velocity[i];

  s.time += h;
  stats.kineticEnergy = kineticEnergy();
  return stats;
}

double DemWorld::totalMass() const {
  double sum = 0.0, comp = 0.0;
  for (double m : state_.mass) {
    const double t = sum + m;
    comp += std::fabs(sum) >= std::fabs(m) ? (sum - t) + m : (m - t) + sum;
    sum = t;
  }
  return sum + comp;
}

double DemWorld::kineticEnergy() const {
  const DemState& s = state_;
  double e = 0.0;
  for (std::size_t i = 0; i < s.position.size(); ++i)
    e += 0.5 * s.mass[i] * s.velocity[i].squaredNorm() +
         0.5 * s.angularVelocity[i].squaredNorm() / s.inverseInertia[i];
  return e;
}

double DemWorld::potentialEnergy() const {
  double e = 0.0;
  for (std::size_t i = 0; i < state_.position.size(); ++i)
    e += state_.mass[i] * settings_.gravity * state_.position[i].z();
  return e;
}

double DemWorld::elasticEnergy(const HeightGrid* grid) const {
  Broadphase broadphase;
  std::vector<std::pair<int, int>> pairs;
  std::vector<Contact> contacts;
  ContactMargins margins;
  margins.tool.assign(tools_.size(), 0.0);
  broadphase.findPairs(state_.position, state_.radius, 0.0, pairs);
  buildContacts(state_, settings_, walls_, tools_, grid, pairs, margins, contacts);
  double e = 0.0;
  for (const Contact& c : contacts)
    if (c.overlap > 0.0) e += 0.4 * c.stiffness * std::pow(c.overlap, 2.5);
  return e;
}

std::uint64_t DemWorld::hash() const {
  Fnv1a h;
  const auto mix = [&h](const void* data, std::size_t bytes) { h.mix(data, bytes); };
  const DemState& s = state_;
  auto mixVectors = [&mix](const std::vector<Eigen::Vector3d>& a) {
    for (const auto& v : a) mix(v.data(), 3 * sizeof(double));
  };
  mixVectors(s.position);
  mixVectors(s.velocity);
  mixVectors(s.angularVelocity);
  mix(s.radius.data(), s.radius.size() * sizeof(double));
  mix(s.mass.data(), s.mass.size() * sizeof(double));
  mix(s.id.data(), s.id.size() * sizeof(std::uint32_t));
  mix(&s.nextId, sizeof(s.nextId));
  mix(&s.time, sizeof(s.time));
  mix(s.wallActive.data(), s.wallActive.size());
  for (const auto& c : s.warmStart) {
    mix(&c.key, sizeof(c.key));
    mix(&c.normal, sizeof(c.normal));
    mix(c.tangent.data(), 3 * sizeof(double));
    mix(c.rolling.data(), 3 * sizeof(double));
  }
  return h.value();
}

void DemWorld::save(StateWriter& out) const {
  const DemState& s = state_;
  out.tag("DEMW");
  out.put(s.position);
  out.put(s.velocity);
  out.put(s.angularVelocity);
  out.put(s.radius);
  out.put(s.mass);
  out.put(s.inverseMass);
  out.put(s.inverseInertia);
  out.put(s.id);
  out.put(s.nextId);
  out.put(s.time);
  out.put(s.wallActive);
  out.put(s.warmStart);
}

void DemWorld::restore(StateReader& in) {
  in.expectTag("DEMW");
  DemState s;
  in.get(s.position);
  const std::size_t n = s.position.size();
  in.getSized(s.velocity, n, "particle velocities");
  in.getSized(s.angularVelocity, n, "particle spins");
  in.getSized(s.radius, n, "particle radii");
  in.getSized(s.mass, n, "particle masses");
  in.getSized(s.inverseMass, n, "particle inverse masses");
  in.getSized(s.inverseInertia, n, "particle inverse inertias");
  in.getSized(s.id, n, "particle ids");
  in.get(s.nextId);
  in.get(s.time);
  in.getSized(s.wallActive, walls_.size(), "walls");
  in.get(s.warmStart);
  state_ = std::move(s);
}

}  // namespace soil
