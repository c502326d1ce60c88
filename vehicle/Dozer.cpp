#include "vehicle/Dozer.h"

#include <btBulletDynamicsCommon.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "soil/SoilWorld.h"

namespace vehicle {

namespace {
// Cutting-edge height above the track bottom (m) at which the blade starts, carried clear of
// the ground; it is also the hinge's zero, where the moldboard stands upright.
constexpr double kStartEdgeHeight = 0.2;
// Sequential-impulse iterations. The soil's forces land on the 1.8 t track bodies and reach the
// 15 t chassis through the fixed joints; 20 iterations keep those joints stiff at that ratio.
constexpr int kSolverIterations = 20;
// Bullet's hinge angle (and its motor and limits) run opposite to the right-handed rotation of
// body B about the hinge axis (btHingeConstraint::getHingeAngle is atan2 of B's y on A's x over
// A's y): angles and speeds cross over with this sign.
constexpr double kBulletHingeSign = -1.0;
// Push-arm cross-section (m, half extents), for drawing only.
constexpr double kArmHalfSection = 0.09;

btVector3 toBt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
Eigen::Vector3d toEigen(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }

btTransform toBt(const Eigen::Isometry3d& t) {
  const Eigen::Matrix3d& r = t.linear();
  btMatrix3x3 basis(r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2));
  return btTransform(basis, toBt(Eigen::Vector3d(t.translation())));
}

Eigen::Isometry3d toEigen(const btTransform& t) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  const btMatrix3x3& b = t.getBasis();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.linear()(i, j) = b[i][j];
  out.translation() = toEigen(t.getOrigin());
  return out;
}

double approach(double value, double target, double step) {
  return value + std::clamp(target - value, -step, step);
}
}  // namespace

// Owns the Bullet world and the dozer's bodies and joints; tears them down in the order Bullet
// needs (constraints, then bodies, then the world).
class VehicleWorld {
 public:
  VehicleWorld() : dispatcher_(&config_), world_(&dispatcher_, &broadphase_, &solver_, &config_) {
    world_.setGravity(btVector3(0.0, 0.0, -soil::kGravity));
    world_.getSolverInfo().m_numIterations = kSolverIterations;
  }
  ~VehicleWorld() {
    for (auto& c : constraints_) world_.removeConstraint(c.get());
    for (auto& b : bodies_) world_.removeRigidBody(b.get());
  }
  VehicleWorld(const VehicleWorld&) = delete;
  VehicleWorld& operator=(const VehicleWorld&) = delete;

  /// A box body. comInBox: its centre of mass in the box's frame (m); the body's frame sits
  /// there, the box shape is offset from it.
  btRigidBody* addBox(double mass, const Eigen::Vector3d& halfExtents, const Eigen::Isometry3d& pose,
                      const Eigen::Vector3d& comInBox = Eigen::Vector3d::Zero()) {
    auto box = std::make_unique<btBoxShape>(toBt(halfExtents));
    btVector3 inertia(0.0, 0.0, 0.0);
    box->calculateLocalInertia(mass, inertia);
    const Eigen::Vector3d d = comInBox;  // parallel axes, for an offset along the box's axes
    inertia += btVector3(mass * (d.y() * d.y() + d.z() * d.z()), mass * (d.x() * d.x() + d.z() * d.z()),
                         mass * (d.x() * d.x() + d.y() * d.y()));
    btCollisionShape* shape = box.get();
    shapes_.push_back(std::move(box));
    if (!comInBox.isZero(0.0)) {
      auto compound = std::make_unique<btCompoundShape>();
      btTransform child;
      child.setIdentity();
      child.setOrigin(toBt(Eigen::Vector3d(-comInBox)));
      compound->addChildShape(child, shape);
      shape = compound.get();
      shapes_.push_back(std::move(compound));
    }
    btRigidBody::btRigidBodyConstructionInfo info(mass, nullptr, shape, inertia);
    info.m_startWorldTransform = toBt(Eigen::Isometry3d(pose * Eigen::Translation3d(comInBox)));
    info.m_linearDamping = 0.0;
    info.m_angularDamping = 0.0;
    bodies_.push_back(std::make_unique<btRigidBody>(info));
    btRigidBody* body = bodies_.back().get();
    body->setActivationState(DISABLE_DEACTIVATION);
    // Group 1, mask 0: the dozer's bodies collide with nothing; the soil grid is the ground.
    world_.addRigidBody(body, 1, 0);
    return body;
  }
  void addConstraint(std::unique_ptr<btTypedConstraint> c) {
    world_.addConstraint(c.get(), true);
    constraints_.push_back(std::move(c));
  }
  btDiscreteDynamicsWorld& world() { return world_; }
  const std::vector<std::unique_ptr<btRigidBody>>& bodies() const { return bodies_; }

  btRigidBody* chassis = nullptr;
  std::array<btRigidBody*, 2> tracks{nullptr, nullptr};  // left, right
  btRigidBody* blade = nullptr;
  btHingeConstraint* hinge = nullptr;
  Eigen::Vector3d pivotInBlade = Eigen::Vector3d::Zero();  // m, hinge pivot in the blade frame
  Eigen::Vector3d chassisCom = Eigen::Vector3d::Zero();    // m, chassis mass centre in its box

 private:
  btDefaultCollisionConfiguration config_;
  btCollisionDispatcher dispatcher_;
  btDbvtBroadphase broadphase_;
  btSequentialImpulseConstraintSolver solver_;
  btDiscreteDynamicsWorld world_;
  std::vector<std::unique_ptr<btCollisionShape>> shapes_;
  std::vector<std::unique_ptr<btRigidBody>> bodies_;
  std::vector<std::unique_ptr<btTypedConstraint>> constraints_;
};

Dozer::Dozer(const DozerSettings& s, const soil::SoilSettings& soil, const soil::HeightGrid& grid)
    : settings_(s), world_(std::make_unique<VehicleWorld>()) {
  const std::string problem = validate(s);
  if (!problem.empty()) throw std::invalid_argument("Dozer: " + problem);

  const double share = 0.5 * totalMass();  // each track carries half the weight
  for (int k = 0; k < 2; ++k)
    contacts_.emplace_back(soil.bekker, soil.material, s.trackLength, s.trackWidth, grid.dx(), share);

  // Pose: heading about z, tilted to the plane through the surface at the ends of the tracks.
  const double psi = soil::degToRad(s.startHeadingDeg);
  const Eigen::Vector3d f(std::cos(psi), std::sin(psi), 0.0), l(-std::sin(psi), std::cos(psi), 0.0);
  const Eigen::Vector3d c0(s.startPosition.x(), s.startPosition.y(), 0.0);
  auto surface = [&grid](const Eigen::Vector3d& p) { return grid.surfaceHeightAt(p.x(), p.y()); };
  const double slopeF =
      (surface(c0 + 0.5 * s.trackLength * f) - surface(c0 - 0.5 * s.trackLength * f)) / s.trackLength;
  const double slopeL =
      (surface(c0 + 0.5 * s.trackGauge * l) - surface(c0 - 0.5 * s.trackGauge * l)) / s.trackGauge;
  const Eigen::Vector3d ex = (f + slopeF * Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d ez = ex.cross(l + slopeL * Eigen::Vector3d::UnitZ()).normalized();
  Eigen::Isometry3d frame = Eigen::Isometry3d::Identity();
  frame.linear().col(0) = ex;
  frame.linear().col(1) = ez.cross(ex);
  frame.linear().col(2) = ez;
  // Sunk to Bekker's static sinkage under its weight (never below bedrock): the first substep
  // then yields the soil to the rut it would rest in, instead of a drop that overshoots.
  const double pressure = share * soil::kGravity / (s.trackLength * s.trackWidth);
  const double depth = surface(c0) - grid.bedrockHeightAt(c0.x(), c0.y());
  const double sinkage =
      std::min(soil::bekkerSinkage(soil.bekker, s.trackWidth, pressure), std::max(0.0, depth));
  frame.translation() = Eigen::Vector3d(c0.x(), c0.y(), surface(c0) - sinkage);
  auto at = [&frame](double x, double y, double z) {
    Eigen::Isometry3d t = frame;
    t.translation() = frame * Eigen::Vector3d(x, y, z);
    return t;
  };

  VehicleWorld& w = *world_;
  // The chassis's own mass centre is placed so that the machine's lies comForwardOffset ahead
  // of the tracks' centre (the tracks are centred, the blade is ahead).
  w.chassisCom = Eigen::Vector3d(
      (totalMass() * s.comForwardOffset - s.bladeMass * s.bladeForwardOffset) / s.chassisMass, 0.0, 0.0);
  w.chassis = w.addBox(s.chassisMass, s.chassisHalfExtents, at(0.0, 0.0, s.chassisHeight), w.chassisCom);
  const Eigen::Vector3d trackHalf(0.5 * s.trackLength, 0.5 * s.trackWidth, 0.5 * s.trackHeight);
  const btTransform chassisInv = w.chassis->getWorldTransform().inverse();
  for (int k = 0; k < 2; ++k) {
    const double side = k == 0 ? 0.5 * s.trackGauge : -0.5 * s.trackGauge;
    w.tracks[k] = w.addBox(s.trackMass, trackHalf, at(0.0, side, 0.5 * s.trackHeight));
    btTransform inTrack;
    inTrack.setIdentity();
    w.addConstraint(std::make_unique<btFixedConstraint>(
        *w.chassis, *w.tracks[k], chassisInv * w.tracks[k]->getWorldTransform(), inTrack));
  }

  // Blade on its hinge. At hinge angle 0 the moldboard stands upright with its cutting edge at
  // kStartEdgeHeight (clamped into the travel range); a positive angle lifts it.
  const double startEdge = std::clamp(kStartEdgeHeight, s.bladeMinHeight, s.bladeMaxHeight);
  const Eigen::Vector3d bladeHalf(0.5 * s.bladeThickness, 0.5 * s.bladeWidth, 0.5 * s.bladeHeight);
  w.blade = w.addBox(s.bladeMass, bladeHalf, at(s.bladeForwardOffset, 0.0, startEdge + 0.5 * s.bladeHeight));
  const double edgeX = s.bladeForwardOffset + 0.5 * s.bladeThickness - s.armPivotForwardOffset;
  const double edgeZ = startEdge - s.armPivotHeight;
  edgeRadius_ = std::hypot(edgeX, edgeZ);
  edgePhase_ = std::atan2(edgeZ, edgeX);
  // Edge height e(a) = pivotHeight + R sin(a + phase); the travel limits are where e reaches
  // bladeMinHeight and bladeMaxHeight (clamped to what the arm's radius can reach).
  auto angleFor = [this, &s](double e) {
    const double q = std::clamp((e - s.armPivotHeight) / edgeRadius_, -1.0, 1.0);
    return std::asin(q) - edgePhase_;
  };
  angleMin_ = angleFor(s.bladeMinHeight);
  angleMax_ = angleFor(s.bladeMaxHeight);

  // Hinge frame on the chassis: origin at the pivot, z axis along -y so that a positive angle
  // raises the blade ahead of the pivot.
  Eigen::Isometry3d pivot = at(s.armPivotForwardOffset, 0.0, s.armPivotHeight);
  Eigen::Matrix3d axes;
  axes.col(0) = Eigen::Vector3d::UnitX();
  axes.col(1) = Eigen::Vector3d::UnitZ();
  axes.col(2) = -Eigen::Vector3d::UnitY();
  pivot.linear() = frame.linear() * axes;
  const btTransform pivotWorld = toBt(pivot);
  const btTransform inChassis = chassisInv * pivotWorld;
  const btTransform inBlade = w.blade->getWorldTransform().inverse() * pivotWorld;
  w.pivotInBlade = toEigen(inBlade.getOrigin());
  auto hinge = std::make_unique<btHingeConstraint>(*w.chassis, *w.blade, inChassis, inBlade);
  hinge->setLimit(std::min(kBulletHingeSign * angleMin_, kBulletHingeSign * angleMax_),
                  std::max(kBulletHingeSign * angleMin_, kBulletHingeSign * angleMax_));
  w.hinge = hinge.get();
  w.addConstraint(std::move(hinge));
}

namespace {
// World pose of the chassis box centre (the body's frame is at its mass centre).
Eigen::Isometry3d chassisBox(const VehicleWorld& w) {
  return toEigen(w.chassis->getWorldTransform()) * Eigen::Translation3d(-w.chassisCom);
}
}  // namespace

Dozer::~Dozer() = default;
Dozer::Dozer(Dozer&&) noexcept = default;
Dozer& Dozer::operator=(Dozer&&) noexcept = default;

double Dozer::totalMass() const {
  return settings_.chassisMass + 2.0 * settings_.trackMass + settings_.bladeMass;
}

double Dozer::stableSubstep() const { return contacts_[0].stableSubstep(0.5 * totalMass()); }

void Dozer::setBladeLoad(const soil::ToolLoad& load) { bladeLoad_ = load; }

void Dozer::advance(double h, double maxSubstep, const Controls& c, soil::HeightGrid& grid,
                    soil::MassLedger& ledger) {
  if (!(h > 0.0) || !(maxSubstep > 0.0))
    throw std::invalid_argument("Dozer::advance: h and maxSubstep must be > 0");
  const double limit = std::min(maxSubstep, stableSubstep());
  // Range-checked before the conversion: a tiny mass or a huge stiffness asks for more substeps
  // than any run can take (and more than an int holds).
  const double wanted = std::ceil(h / limit - 1e-9);
  if (!(wanted <= kMaxSubsteps))
    throw std::range_error("the vehicle needs " + std::to_string(wanted) + " substeps of at most " +
                           std::to_string(limit) + " s in a step of " + std::to_string(h) +
                           " s; the cap is " + std::to_string(kMaxSubsteps));
  const int n = std::max(1, static_cast<int>(wanted));
  const double hv = h / n;
  budget_ = TractionBudget{};
  for (int k = 0; k < n; ++k) substep(hv, c, grid, ledger);
  for (double* term : {&budget_.thrust, &budget_.compaction, &budget_.bulldozing, &budget_.grade,
                       &budget_.blade, &budget_.hull, &budget_.inertia})
    *term /= n;
  lastSubsteps_ = n;
}

double Dozer::holdLiftCommand(double depth, const soil::HeightGrid& grid) const {
  const DozerSettings& s = settings_;
  const soil::ToolShape blade = bladeTool();
  const Eigen::Vector3d edge =
      blade.pose * Eigen::Vector3d(blade.halfExtents.x(), 0.0, -blade.halfExtents.z());
  const Eigen::Vector3d vEdge = blade.velocityAt(edge);
  Eigen::Vector3d ahead = chassisBox(*world_).linear().col(0);
  ahead.z() = 0.0;
  if (!(ahead.norm() > 1e-6)) return 0.0;  // pointing straight up or down: no ground ahead to read
  ahead.normalize();
  const Eigen::Vector3d near = edge + s.holdLookahead * ahead;
  const Eigen::Vector3d far = near + s.holdBaseline * ahead;
  const double zNear = grid.surfaceHeightAt(near.x(), near.y());
  const double slope = (grid.surfaceHeightAt(far.x(), far.y()) - zNear) / s.holdBaseline;
  const double target = zNear - slope * s.holdLookahead - depth;  // m, world z asked of the edge
  // The edge rises at the lift speed plus what the body's pitch and heave give it; the lift
  // supplies the rest of the rate asked: the error over the time constant plus the ground's own
  // rise under the travel (slope times the edge's speed along the heading).
  const double fromBody = vEdge.z() - liftSpeed_;
  const double rate = (target - edge.z()) / s.holdTimeConstant + slope * vEdge.dot(ahead) - fromBody;
  return std::clamp(rate / s.bladeLiftSpeed, -1.0, 1.0);
}

void Dozer::driveBlade(double hv, const Controls& c, const soil::HeightGrid& grid) {
  const DozerSettings& s = settings_;
  // The lift speed follows the valve command at the hydraulic acceleration limit; the depth
  // hold opens the valve itself.
  const double command = c.hold ? holdLiftCommand(c.holdDepth, grid) : std::clamp(c.bladeLift, -1.0, 1.0);
  const double target = command * s.bladeLiftSpeed;
  liftSpeed_ = approach(liftSpeed_, target, s.bladeLiftAccel * hv);
  const double angle = kBulletHingeSign * world_->hinge->getHingeAngle();
  // d(edge height)/d(angle): the edge's horizontal reach from the pivot, kept away from zero.
  const double reach = std::max(0.2 * edgeRadius_, edgeRadius_ * std::cos(angle + edgePhase_));
  double omega = liftSpeed_ / reach;
  // The cylinder stops at the end of its travel: no angular speed that would pass a limit.
  omega = std::clamp(omega, std::min(0.0, (angleMin_ - angle) / hv), std::max(0.0, (angleMax_ - angle) / hv));
  if (std::fabs(omega * reach) < std::fabs(liftSpeed_)) liftSpeed_ = omega * reach;
  world_->hinge->enableAngularMotor(true, kBulletHingeSign * omega, s.bladeLiftMaxTorque * hv);
}

void Dozer::substep(double hv, const Controls& c, soil::HeightGrid& grid, soil::MassLedger& ledger) {
  const DozerSettings& s = settings_;
  VehicleWorld& w = *world_;
  driveBlade(hv, c, grid);

  // The force balance along the heading: the external forces this substep, and the momentum.
  const Eigen::Vector3d ahead = chassisBox(w).linear().col(0);
  auto momentum = [&w]() {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    for (const auto& b : w.bodies()) p += toEigen(b->getLinearVelocity()) / b->getInvMass();
    return p;
  };
  const Eigen::Vector3d momentumBefore = momentum();
  budget_.grade += -soil::kGravity * totalMass() * ahead.z();
  budget_.blade += bladeLoad_.force.dot(ahead);
  for (const soil::ToolLoad& l : hullLoads_) budget_.hull += l.force.dot(ahead);

  const double steer = std::clamp(c.steer, -1.0, 1.0) * s.steerRatio;
  const double throttle = std::clamp(c.throttle, -1.0, 1.0);
  for (int k = 0; k < 2; ++k) {
    btRigidBody* body = w.tracks[k];
    const Eigen::Isometry3d bodyPose = toEigen(body->getWorldTransform());
    soil::TrackState state;
    state.pose = bodyPose * Eigen::Translation3d(0.0, 0.0, -0.5 * s.trackHeight);
    const Eigen::Vector3d arm = state.pose.translation() - bodyPose.translation();
    const Eigen::Vector3d omega = toEigen(body->getAngularVelocity());
    state.angularVelocity = omega;
    state.linearVelocity = toEigen(body->getLinearVelocity()) + omega.cross(arm);
    state.beltSpeed = beltSpeed_[k];
    const soil::TrackContactResult r = contacts_[k].step(state, hv, grid, ledger);
    lastContact_[k] = r;
    budget_.thrust += r.shearWorld.dot(ahead);
    budget_.compaction += r.resistanceWorld.dot(ahead);
    budget_.bulldozing += (r.force - r.shearWorld - r.resistanceWorld).dot(ahead);
    body->applyCentralForce(toBt(r.force));
    body->applyTorque(toBt(Eigen::Vector3d(r.torque + arm.cross(r.force))));

    // Driveline: the sprocket pushes the belt toward its commanded speed with at most the
    // driveline's force and the engine's power (half of each per track); the soil's shear on
    // the belt resists. Brakes hold the belt with the full force limit and need no power.
    const double u = std::clamp(k == 0 ? throttle - steer : throttle + steer, -1.0, 1.0);
    const double command = c.brake ? 0.0 : (u >= 0.0 ? u * s.maxBeltSpeed : u * s.maxReverseSpeed);
    double forceLimit = 0.5 * s.maxTractiveForce;
    if (!c.brake && std::fabs(beltSpeed_[k]) > 0.0)
      forceLimit = std::min(forceLimit, 0.5 * s.enginePower / std::fabs(beltSpeed_[k]));
    const double needed = s.beltInertiaMass * (command - beltSpeed_[k]) / hv + r.shearForce;
    const double drive = std::clamp(needed, -forceLimit, forceLimit);
    beltSpeed_[k] += hv * (drive - r.shearForce) / s.beltInertiaMass;
  }

  w.blade->applyCentralForce(toBt(bladeLoad_.force));
  w.blade->applyTorque(toBt(bladeLoad_.torque));
  // The hull loads act about the box centres; the chassis's mass centre lies off its box centre.
  const Eigen::Isometry3d chassis = chassisBox(w);
  const btVector3 offset = toBt(chassis.translation()) - w.chassis->getCenterOfMassPosition();
  w.chassis->applyForce(toBt(hullLoads_[0].force), offset);
  w.chassis->applyTorque(toBt(hullLoads_[0].torque));
  for (int k = 0; k < 2; ++k) {
    w.tracks[k]->applyCentralForce(toBt(hullLoads_[1 + k].force));
    w.tracks[k]->applyTorque(toBt(hullLoads_[1 + k].torque));
  }
  w.world().stepSimulation(hv, 0);
  budget_.inertia -= (momentum() - momentumBefore).dot(ahead) / hv;
}

soil::ToolShape Dozer::bladeTool() const {
  const btRigidBody* b = world_->blade;
  soil::ToolShape t;
  t.pose = toEigen(b->getWorldTransform());
  t.halfExtents = Eigen::Vector3d(0.5 * settings_.bladeThickness, 0.5 * settings_.bladeWidth,
                                  0.5 * settings_.bladeHeight);
  t.linearVelocity = toEigen(b->getLinearVelocity());
  t.angularVelocity = toEigen(b->getAngularVelocity());
  return t;
}

std::vector<soil::ToolShape> Dozer::hullTools() const {
  const VehicleWorld& w = *world_;
  const DozerSettings& s = settings_;
  std::vector<soil::ToolShape> tools;
  auto add = [&](const btRigidBody* body, const Eigen::Isometry3d& box, const Eigen::Vector3d& half) {
    soil::ToolShape t;
    t.pose = box;
    t.halfExtents = half;
    t.angularVelocity = toEigen(body->getAngularVelocity());
    t.linearVelocity = toEigen(body->getLinearVelocity()) +
                       t.angularVelocity.cross(box.translation() - toEigen(body->getCenterOfMassPosition()));
    t.cuts = false;
    tools.push_back(t);
  };
  add(w.chassis, chassisBox(w), s.chassisHalfExtents);
  const Eigen::Vector3d trackHalf(0.5 * s.trackLength, 0.5 * s.trackWidth, 0.5 * s.trackHeight);
  for (const btRigidBody* track : w.tracks) add(track, toEigen(track->getWorldTransform()), trackHalf);
  return tools;
}

void Dozer::setHullLoads(const std::vector<soil::ToolLoad>& loads) {
  for (std::size_t k = 0; k < hullLoads_.size(); ++k)
    hullLoads_[k] = k < loads.size() ? loads[k] : soil::ToolLoad{};
}

DozerTelemetry Dozer::telemetry() const {
  const VehicleWorld& w = *world_;
  DozerTelemetry t;
  const Eigen::Isometry3d chassis = chassisBox(w);
  t.position = chassis.translation();
  t.velocity = toEigen(w.chassis->getLinearVelocity()) +
               toEigen(w.chassis->getAngularVelocity())
                   .cross(chassis.translation() - toEigen(w.chassis->getCenterOfMassPosition()));
  const Eigen::Vector3d ex = chassis.linear().col(0);
  t.heading = std::atan2(ex.y(), ex.x());
  t.forwardSpeed = t.velocity.dot(ex);
  t.yawRate = w.chassis->getAngularVelocity().z();
  for (int k = 0; k < 2; ++k) {
    t.tracks[k].beltSpeed = beltSpeed_[k];
    t.tracks[k].slip = lastContact_[k].slip;
    t.tracks[k].meanSinkage = lastContact_[k].meanSinkage;
    t.tracks[k].shearForce = lastContact_[k].shearForce;
  }
  const soil::ToolShape blade = bladeTool();
  const Eigen::Vector3d edge =
      blade.pose * Eigen::Vector3d(blade.halfExtents.x(), 0.0, -blade.halfExtents.z());
  t.bladeEdgeHeight = edge.z();
  t.bladeEdgeRelative = (chassis.inverse() * edge).z() + settings_.chassisHeight;
  t.budget = budget_;
  t.substeps = lastSubsteps_;
  return t;
}

std::vector<BodyBox> Dozer::bodyBoxes() const {
  const VehicleWorld& w = *world_;
  const DozerSettings& s = settings_;
  std::vector<BodyBox> boxes;
  boxes.push_back({chassisBox(w), s.chassisHalfExtents, BodyBox::Part::Chassis});
  const Eigen::Vector3d trackHalf(0.5 * s.trackLength, 0.5 * s.trackWidth, 0.5 * s.trackHeight);
  for (const btRigidBody* track : w.tracks)
    boxes.push_back({toEigen(track->getWorldTransform()), trackHalf, BodyBox::Part::Track});
  const soil::ToolShape blade = bladeTool();
  boxes.push_back({blade.pose, blade.halfExtents, BodyBox::Part::Blade});
  // Push arms: from the pivot, on each track frame, to the lower back of the moldboard.
  for (double side : {0.5 * s.trackGauge, -0.5 * s.trackGauge}) {
    const Eigen::Vector3d from(w.pivotInBlade.x(), side, w.pivotInBlade.z());
    const Eigen::Vector3d to(-blade.halfExtents.x(), side, -0.5 * blade.halfExtents.z());
    const Eigen::Vector3d along = to - from;
    Eigen::Isometry3d local = Eigen::Isometry3d::Identity();
    local.linear() =
        Eigen::AngleAxisd(std::atan2(-along.z(), along.x()), Eigen::Vector3d::UnitY()).toRotationMatrix();
    local.translation() = 0.5 * (from + to);
    boxes.push_back({blade.pose * local,
                     Eigen::Vector3d(0.5 * along.norm(), kArmHalfSection, kArmHalfSection),
                     BodyBox::Part::Arm});
  }
  return boxes;
}

namespace {
// Adds a Bullet vector to a digest.
void mixVector(soil::Fnv1a& f, const btVector3& v) {
  const double xyz[3] = {v.x(), v.y(), v.z()};
  f.mix(xyz, sizeof xyz);
}
}  // namespace

std::uint64_t Dozer::stateHash() const {
  soil::Fnv1a f;
  for (const auto& b : world_->bodies()) {
    const btTransform& t = b->getWorldTransform();
    mixVector(f, t.getOrigin());
    for (int i = 0; i < 3; ++i) mixVector(f, t.getBasis()[i]);
    mixVector(f, b->getLinearVelocity());
    mixVector(f, b->getAngularVelocity());
  }
  f.mix(beltSpeed_.data(), sizeof(double) * beltSpeed_.size());
  f.mix(&liftSpeed_, sizeof liftSpeed_);
  for (const soil::TrackSoilContact& c : contacts_)
    for (int r = 0; r < c.rows(); ++r) {
      const Eigen::Vector2d j = c.shearDisplacement(r);
      f.mix(j.data(), 2 * sizeof(double));
    }
  return f.value();
}

bool Dozer::finite() const {
  for (const auto& b : world_->bodies()) {
    const btTransform& t = b->getWorldTransform();
    const Eigen::Isometry3d pose = toEigen(t);
    if (!pose.matrix().allFinite() || !toEigen(b->getLinearVelocity()).allFinite() ||
        !toEigen(b->getAngularVelocity()).allFinite())
      return false;
  }
  for (double v : beltSpeed_)
    if (!std::isfinite(v)) return false;
  return std::isfinite(liftSpeed_);
}

soil::ToolSet Dozer::tools(bool withHull) const {
  soil::ToolSet set;
  set.blade = bladeTool();
  if (withHull) set.hull = hullTools();
  return set;
}

void Dozer::setSoilLoads(const soil::ToolLoads& loads) {
  setBladeLoad(loads.blade);
  setHullLoads(loads.hull);
}

namespace {
// A Bullet vector as three doubles (btVector3 carries a fourth, unused lane).
void putVector(soil::StateWriter& out, const btVector3& v) {
  out.put(v.x());
  out.put(v.y());
  out.put(v.z());
}
btVector3 getVector(soil::StateReader& in) {
  double x = 0.0, y = 0.0, z = 0.0;
  in.get(x);
  in.get(y);
  in.get(z);
  return btVector3(x, y, z);
}
void putTransform(soil::StateWriter& out, const btTransform& t) {
  for (int r = 0; r < 3; ++r) putVector(out, t.getBasis()[r]);
  putVector(out, t.getOrigin());
}
btTransform getTransform(soil::StateReader& in) {
  btMatrix3x3 basis;
  for (int r = 0; r < 3; ++r) basis[r] = getVector(in);
  const btVector3 origin = getVector(in);
  return btTransform(basis, origin);
}
}  // namespace

void Dozer::save(soil::StateWriter& out) const {
  out.tag("DOZR");
  out.put(static_cast<std::uint64_t>(world_->bodies().size()));
  for (const auto& b : world_->bodies()) {
    putTransform(out, b->getWorldTransform());
    putTransform(out, b->getInterpolationWorldTransform());
    putVector(out, b->getLinearVelocity());
    putVector(out, b->getAngularVelocity());
    putVector(out, b->getInterpolationLinearVelocity());
    putVector(out, b->getInterpolationAngularVelocity());
  }
  for (const soil::TrackSoilContact& c : contacts_) c.save(out);
  out.put(beltSpeed_);
  out.put(lastContact_);
  out.put(liftSpeed_);
  out.put(lastSubsteps_);
  out.put(bladeLoad_);
  out.put(hullLoads_);
}

void Dozer::restore(soil::StateReader& in) {
  in.expectTag("DOZR");
  std::uint64_t bodies = 0;
  in.get(bodies);
  if (bodies != world_->bodies().size())
    throw std::runtime_error("the saved dozer has " + std::to_string(bodies) + " bodies, this one " +
                             std::to_string(world_->bodies().size()));
  for (const auto& b : world_->bodies()) {
    const btTransform pose = getTransform(in), interpolated = getTransform(in);
    const btVector3 v = getVector(in), w = getVector(in), vi = getVector(in), wi = getVector(in);
    // setCenterOfMassTransform also refreshes the world inertia tensor from the pose, exactly as
    // the step that produced the pose did.
    b->setCenterOfMassTransform(pose);
    b->setInterpolationWorldTransform(interpolated);
    b->setLinearVelocity(v);
    b->setAngularVelocity(w);
    b->setInterpolationLinearVelocity(vi);
    b->setInterpolationAngularVelocity(wi);
  }
  for (soil::TrackSoilContact& c : contacts_) c.restore(in);
  in.get(beltSpeed_);
  in.get(lastContact_);
  in.get(liftSpeed_);
  in.get(lastSubsteps_);
  in.get(bladeLoad_);
  in.get(hullLoads_);
}

}  // namespace vehicle
