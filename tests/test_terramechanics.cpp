// Tracks on soil against closed forms: Bekker's static sinkage of a resting plate and track,
// Wong's thrust at a held slip (Janosi-Hanamoto integrated over the contact), and exact mass
// with a rigid bedrock under a track that drives, turns, digs in and leaves the grid.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "soil/detail/Terramechanics.h"

using soil::BekkerParams;
using soil::GridSpec;
using soil::HeightGrid;
using soil::MassLedger;
using soil::SoilMaterial;
using soil::TrackSoilContact;
using soil::TrackState;

namespace {
constexpr double kGravity = 9.81;

HeightGrid flatGrid(double sizeX, double sizeY, double dx, double depth, double rho) {
  GridSpec s;
  s.nx = static_cast<int>(std::lround(sizeX / dx));
  s.ny = static_cast<int>(std::lround(sizeY / dx));
  s.dx = dx;
  const std::size_t n = static_cast<std::size_t>(s.nx) * s.ny;
  return HeightGrid(s, std::vector<double>(n, 0.0), std::vector<double>(n, -depth), rho);
}

struct SinkageCase {
  const char* name;
  double length, width, mass;
};

// A plate or track set on deep soil and loaded by its own weight, integrated as a 1-DoF mass
// (symplectic Euler, as Bullet does). The weight ramps up over `ramp` seconds (0: released at
// once) and is then held until the plate rests.
double restingSinkage(const SinkageCase& c, double h, double ramp, double duration) {
  BekkerParams bekker;
  SoilMaterial material;
  HeightGrid grid = flatGrid(8.0, 4.0, 0.1, 2.0, 1800.0);
  MassLedger ledger;
  TrackSoilContact contact(bekker, material, c.length, c.width, grid.dx(), c.mass);
  TrackState track;
  double z = 0.0, v = 0.0;
  const int steps = static_cast<int>(std::lround(duration / h));
  for (int s = 0; s < steps; ++s) {
    track.pose.translation() = Eigen::Vector3d(4.03, 2.02, z);
    track.linearVelocity = Eigen::Vector3d(0.0, 0.0, v);
    const soil::TrackContactResult r = contact.step(track, h, grid, ledger);
    const double load = ramp > 0.0 ? std::min(1.0, s * h / ramp) : 1.0;
    v += h * (r.force.z() / c.mass - load * kGravity);
    z += h * v;
  }
  return -z;
}
}  // namespace

TEST(Terramechanics, StaticSinkageMatchesBekker) {
  // Bekker's sinkage is a quasi-static result (his plate test loads slowly): the weight ramps up
  // over 15 s, much slower than the contact's dynamics. Released at once instead, the plate sinks
  // beyond it: the soil's plastic pressure is rate-independent and gives no work back, so the
  // plate stops where the work of the pressure equals the weight's, W z = A k z^(n+1) / (n+1),
  // i.e. at (n+1)^(1/n) times the static sinkage (1.960 for n = 1.1).
  const BekkerParams bekker;
  const SinkageCase cases[] = {{"track 2.7 x 0.56 m, 10 t", 2.7, 0.56, 10000.0},
                               {"plate 0.6 x 0.6 m, 2 t", 0.6, 0.6, 2000.0}};
  const double dropFactor = std::pow(bekker.n + 1.0, 1.0 / bekker.n);
  for (const SinkageCase& c : cases) {
    const double pressure = c.mass * kGravity / (c.length * c.width);
    const double expected = soil::bekkerSinkage(bekker, c.width, pressure);
    const double measured = restingSinkage(c, 1.0 / 240.0, 15.0, 20.0);
    const double err = (measured - expected) / expected;
    const double dropped = restingSinkage(c, 1.0 / 240.0, 0.0, 5.0);
    const double dropErr = (dropped / expected - dropFactor) / dropFactor;
    std::printf(
        "[sinkage] %-28s p = %6.1f kPa  Bekker %.5f m  measured %.5f m  error %+.3f%%;"
        " released at once %.5f m = %.4f x static (energy balance %.4f, error %+.3f%%)\n",
        c.name, pressure / 1e3, expected, measured, 100.0 * err, dropped, dropped / expected, dropFactor,
        100.0 * dropErr);
    EXPECT_LT(std::fabs(err), 0.02) << c.name;
    EXPECT_LT(std::fabs(dropErr), 0.02) << c.name;
  }
}

TEST(Terramechanics, ThrustAtHeldSlipMatchesWong) {
  const BekkerParams bekker;
  const SoilMaterial material;
  const double length = 2.7, width = 0.56, load = 98100.0, beltSpeed = 2.0;
  const double pressure = load / (length * width);
  // Held at Bekker's sinkage for this pressure: fresh soil at the leading row yields at exactly
  // p and the rows behind carry p elastically, so the pressure is uniform.
  const double sinkage = soil::bekkerSinkage(bekker, width, pressure);
  const double h = 1.0 / 240.0;
  for (double slip : {0.05, 0.1, 0.2, 0.4, 0.8}) {
    HeightGrid grid = flatGrid(14.0, 3.0, 0.1, 2.0, 1800.0);
    MassLedger ledger;
    TrackSoilContact contact(bekker, material, length, width, grid.dx(), load / kGravity);
    TrackState track;
    track.beltSpeed = beltSpeed;
    const double groundSpeed = (1.0 - slip) * beltSpeed;
    track.linearVelocity = Eigen::Vector3d(groundSpeed, 0.0, 0.0);
    const int steps = static_cast<int>(std::lround(4.0 / h));
    const int averaged = static_cast<int>(std::lround(0.5 / h));
    double thrust = 0.0, normal = 0.0, slipSeen = 0.0;
    for (int s = 0; s < steps; ++s) {
      track.pose.translation() = Eigen::Vector3d(1.6 + groundSpeed * s * h, 1.5, -sinkage);
      const soil::TrackContactResult r = contact.step(track, h, grid, ledger);
      if (s >= steps - averaged) {
        thrust += r.shearForce / averaged;
        normal += r.normalLoad / averaged;
        slipSeen = r.slip;
      }
    }
    const double expected = soil::wongThrust(bekker, length, width, normal, slip);
    const double err = (thrust - expected) / expected;
    std::printf("[thrust] i = %.2f  W = %7.0f N  Wong %8.1f N  measured %8.1f N  error %+.3f%%\n", slip,
                normal, expected, thrust, 100.0 * err);
    EXPECT_NEAR(normal, load, 0.01 * load) << "uniform pressure at Bekker's sinkage";
    EXPECT_NEAR(slipSeen, slip, 1e-12);
    EXPECT_LT(std::fabs(err), 0.05) << "slip " << slip;
  }
}

// Bekker's compaction resistance at more than one operating point: a track driven over fresh
// ground at a small held slip and held at Bekker's static sinkage z of its load meets the motion
// resistance R_c = b (kc / b + kphi) z^(n+1) / (n+1), the plastic work of its rut per metre. Two
// loads on the default sand (98.1 kN, the default machine's share, and half of it) and the
// 98.1 kN load on a softer sand (kphi x 0.3, a deeper rut); allowed 3% (the rut's cells are
// entered a row at a time, and the elastic deflection p / k_e is taken off the plastic rut).
TEST(Terramechanics, CompactionResistanceMatchesBekkerAtTwoLoadsAndTwoSoils) {
  const SoilMaterial material;
  const double length = 2.7, width = 0.56, beltSpeed = 2.0, slip = 0.05, h = 1.0 / 240.0;
  struct Point {
    double load, kphiScale;
  };
  for (const Point& pt : {Point{98100.0, 1.0}, Point{49050.0, 1.0}, Point{98100.0, 0.3}}) {
    BekkerParams bekker;
    bekker.kphi *= pt.kphiScale;
    const double pressure = pt.load / (length * width);
    const double sinkage = soil::bekkerSinkage(bekker, width, pressure);
    HeightGrid grid = flatGrid(14.0, 3.0, 0.1, 2.0, 1800.0);
    MassLedger ledger;
    TrackSoilContact contact(bekker, material, length, width, grid.dx(), pt.load / kGravity);
    TrackState track;
    track.beltSpeed = beltSpeed;
    const double groundSpeed = (1.0 - slip) * beltSpeed;
    track.linearVelocity = Eigen::Vector3d(groundSpeed, 0.0, 0.0);
    const int steps = static_cast<int>(std::lround(4.0 / h));
    const int averaged = static_cast<int>(std::lround(0.5 / h));
    double resistance = 0.0;
    for (int s = 0; s < steps; ++s) {
      track.pose.translation() = Eigen::Vector3d(1.6 + groundSpeed * s * h, 1.5, -sinkage);
      const soil::TrackContactResult r = contact.step(track, h, grid, ledger);
      if (s >= steps - averaged) resistance += r.motionResistance / averaged;
    }
    const double n1 = bekker.n + 1.0;
    const double expected = width * (bekker.kc / width + bekker.kphi) * std::pow(sinkage, n1) / n1;
    const double err = (resistance - expected) / expected;
    std::printf(
        "[R_c] W = %6.0f N, kphi x %.1f: static sinkage %.4f m, Bekker R_c %7.1f N, measured %7.1f N, "
        "error %+.2f%%\n",
        pt.load, pt.kphiScale, sinkage, expected, resistance, 100.0 * err);
    EXPECT_LT(std::fabs(err), 0.03) << pt.load << " " << pt.kphiScale;
  }
}

TEST(Terramechanics, MassExactAndNothingBelowBedrock) {
  const BekkerParams bekker;
  const SoilMaterial material;
  // Thin soil (0.12 m on bedrock): compaction alone cannot take the rut, so mass goes to the
  // sides; the track turns, digs below bedrock and drives off the grid's edge.
  HeightGrid grid = flatGrid(6.0, 4.0, 0.1, 0.12, 1800.0);
  MassLedger ledger;
  const double initial = grid.totalMass();
  TrackSoilContact contact(bekker, material, 2.7, 0.56, grid.dx(), 10000.0);
  TrackState track;
  track.beltSpeed = 1.5;
  const double h = 1.0 / 240.0;
  const int steps = 2400;
  const double yawRate = 0.4;
  double worstDrift = 0.0, worstBelowBedrock = 0.0;
  bool finite = true;
  for (int s = 0; s < steps; ++s) {
    const double t = s * h;
    const double yaw = yawRate * t;
    const Eigen::Vector3d forward(std::cos(yaw), std::sin(yaw), 0.0);
    const double depth = std::min(0.2, 0.05 * t);  // reaches the bedrock at t = 2.4 s
    const Eigen::Vector3d position(1.5 + 0.9 * t, 1.2 + 0.35 * t, -depth);
    track.pose = Eigen::Translation3d(position) * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ());
    track.linearVelocity = 0.9 * forward + Eigen::Vector3d(0.0, 0.35, -0.05 * (depth < 0.2));
    track.angularVelocity = Eigen::Vector3d(0.0, 0.0, yawRate);
    const soil::TrackContactResult r = contact.step(track, h, grid, ledger);
    finite = finite && r.force.allFinite() && r.torque.allFinite();
    worstDrift = std::max(worstDrift, std::fabs(ledger.total(grid.totalMass()) - initial) / initial);
    for (int j = 0; j < grid.ny(); ++j)
      for (int i = 0; i < grid.nx(); ++i)
        worstBelowBedrock = std::max(worstBelowBedrock, grid.bedrock(i, j) - grid.height(i, j));
  }
  std::printf(
      "[mass] left the domain %.3f kg of %.1f kg, worst relative drift %.3e, "
      "worst depth below bedrock %.3e m\n",
      ledger.leftDomain, initial, worstDrift, worstBelowBedrock);
  EXPECT_TRUE(finite);
  EXPECT_GT(ledger.leftDomain, 0.0) << "the test should push mass off the grid";
  EXPECT_LE(worstDrift, 1e-12);
  EXPECT_LE(worstBelowBedrock, 0.0);
}

TEST(Terramechanics, BedrockCarriesTheLoadAsARigidFloor) {
  // 40 t on a track standing on 5 cm of soil: it presses through to bedrock and rests there,
  // penetrating it only by the penalty's static deflection W / (k_e A).
  const BekkerParams bekker;
  const SoilMaterial material;
  HeightGrid grid = flatGrid(6.0, 3.0, 0.1, 0.05, 1800.0);
  MassLedger ledger;
  const double mass = 40000.0, h = 1.0 / 240.0;
  TrackSoilContact contact(bekker, material, 2.7, 0.56, grid.dx(), mass);
  TrackState track;
  double z = 0.0, v = 0.0;
  for (int s = 0; s < 4800; ++s) {
    track.pose.translation() = Eigen::Vector3d(3.0, 1.5, z);
    track.linearVelocity = Eigen::Vector3d(0.0, 0.0, v);
    const soil::TrackContactResult r = contact.step(track, h, grid, ledger);
    v += h * (r.force.z() / mass - kGravity);
    z += h * v;
  }
  const double deflection = mass * kGravity / (bekker.elasticStiffness * 2.7 * 0.56);
  std::printf("[bedrock] rests %.6f m below bedrock, penalty deflection %.6f m\n", -0.05 - z, deflection);
  // The floor takes the weight: the track goes no deeper into it than the penalty's static
  // deflection, and the soil between plate and rock is squeezed out, so no film carries a share
  // of the load that would hold the track short of that deflection (a film kept there carried
  // 20 % of it).
  const double depth = -0.05 - z;
  EXPECT_LE(depth, deflection * (1.0 + 1e-9));
  EXPECT_GT(depth, 0.9 * deflection);
  for (int j = 0; j < grid.ny(); ++j)
    for (int i = 0; i < grid.nx(); ++i) EXPECT_GE(grid.height(i, j), grid.bedrock(i, j));
}

TEST(Terramechanics, StableSubstepFollowsContactStiffness) {
  const BekkerParams bekker;
  const SoilMaterial material;
  TrackSoilContact contact(bekker, material, 2.7, 0.56, 0.1, 10000.0);
  const double omega = std::sqrt(bekker.elasticStiffness * 2.7 * 0.56 / 10000.0);
  EXPECT_NEAR(contact.stableSubstep(10000.0), 1.0 / omega, 1e-15);
  EXPECT_EQ(contact.rows(), 27);
  EXPECT_EQ(contact.columns(), 6);
  // Critical damping of 10 t on k_e A.
  EXPECT_NEAR(contact.damping() * 2.7 * 0.56, 2.0 * std::sqrt(bekker.elasticStiffness * 2.7 * 0.56 * 1e4),
              1e-6);
}

TEST(Terramechanics, SlipIsWongsSlipAndSkidWithinTheUnitRange) {
  // Wong: slip 1 - v / v_b while the belt is the faster (driving), skid v_b / v - 1 while the
  // ground is (braking); both within [-1, 1], for either direction of travel, and continuous
  // through rest (they read 16.5, 4.1 and -6.0 near zero speeds before).
  for (double vb = -4.0; vb <= 4.0; vb += 0.0625)
    for (double v = -4.0; v <= 4.0; v += 0.0625) {
      const double s = soil::trackSlip(vb, v);
      ASSERT_GE(s, -1.0) << vb << " " << v;
      ASSERT_LE(s, 1.0) << vb << " " << v;
      if (vb * v > 0.0 && std::fabs(vb) >= std::fabs(v) && std::fabs(vb) > 0.05) {
        EXPECT_NEAR(s, 1.0 - v / vb, 1e-12) << vb << " " << v;
      }
      if (vb * v > 0.0 && std::fabs(v) > std::fabs(vb) && std::fabs(v) > 0.05) {
        EXPECT_NEAR(s, vb / v - 1.0, 1e-12) << vb << " " << v;
      }
      if (vb * v < 0.0) {
        EXPECT_EQ(std::fabs(s), 1.0) << vb << " " << v;  // opposite ways: full
      }
    }
  EXPECT_EQ(soil::trackSlip(0.0, 0.0), 0.0);
  EXPECT_EQ(soil::trackSlip(2.9, 0.0), 1.0);              // spinning in place
  EXPECT_EQ(soil::trackSlip(0.0, -1.0), -1.0);            // locked belt sliding back
  EXPECT_NEAR(soil::trackSlip(-2.0, -1.5), 0.25, 1e-12);  // reversing reads as forward
  // Near rest it fades to 0 with the speeds: no jump at a still belt.
  EXPECT_NEAR(soil::trackSlip(1e-3, -2e-3), -3e-3 / 0.05, 1e-12);  // signed along the ground
}

TEST(Terramechanics, ShearUnloadsElasticallyWhenTheSlipReverses) {
  // A track spun at full slip (belt 2 m/s, ground still) for 2 s mobilises the soil's whole
  // strength. Then the belt stops and the track moves forward, slowly, over the ground (the
  // machine lurching as the thrust lets go): Janosi-Hanamoto is a loading curve, and unloading
  // follows the curve's initial stiffness (c + p tan phi) / K (Wong's repetitive shear tests),
  // so the thrust falls by about the share moved / K: half after K / 2, nearly all after K.
  // Taken as an elastic displacement instead (the model before), j ~ i x ~ 1 m at the rear rows
  // kept the full strength until the track had moved a metre.
  const BekkerParams bekker;
  const SoilMaterial material;
  const double length = 2.7, width = 0.56, load = 98100.0, h = 1.0 / 240.0;
  const double sinkage = soil::bekkerSinkage(bekker, width, load / (length * width));
  HeightGrid grid = flatGrid(8.0, 3.0, 0.1, 2.0, 1800.0);
  MassLedger ledger;
  TrackSoilContact contact(bekker, material, length, width, grid.dx(), load / kGravity);
  TrackState track;
  track.pose.translation() = Eigen::Vector3d(3.0, 1.5, -sinkage);
  track.beltSpeed = 2.0;
  double full = 0.0;
  for (int s = 0; s < 480; ++s) full = contact.step(track, h, grid, ledger).shearForce;
  track.beltSpeed = 0.0;
  const double speed = 0.005, k = bekker.shearModulusK;  // m/s: 1.2 mm per substep
  track.linearVelocity = Eigen::Vector3d(speed, 0.0, 0.0);
  double atHalf = 0.0, atOne = 0.0, x = 3.0;
  for (int s = 1; x < 3.0 + k; ++s) {
    x = 3.0 + speed * h * s;
    track.pose.translation() = Eigen::Vector3d(x, 1.5, -sinkage);
    const double f = contact.step(track, h, grid, ledger).shearForce;
    if (x <= 3.0 + 0.5 * k) atHalf = f;
    atOne = f;
  }
  std::printf("[unload] thrust at full slip %.0f N; after K/2 forward %.0f N (%.3f), after K %.0f N (%.3f)\n",
              full, atHalf, atHalf / full, atOne, atOne / full);
  EXPECT_GT(full, 0.9 * soil::wongThrust(bekker, length, width, load, 1.0));
  EXPECT_NEAR(atHalf / full, 0.5, 0.1);
  EXPECT_LT(std::fabs(atOne / full), 0.1);
}
