// The Bullet dozer on the soil grid: top speed from the driveline, skid steering, the blade's
// hydraulic travel, determinism, and a stability matrix over soil stiffness, step and slope.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "soil/detail/Excavation.h"
#include "soil/detail/Terramechanics.h"
#include "vehicle/Dozer.h"

using soil::GridSpec;
using soil::HeightGrid;
using soil::MassLedger;
using vehicle::Controls;
using vehicle::Dozer;
using vehicle::DozerSettings;
using vehicle::KeyState;

namespace {
constexpr double kMaxSubstep = 1.0 / 240.0;  // s, the scene default

// Flat or sloped (rising along +x) grid with bedrock `depth` below the surface.
HeightGrid makeGrid(double x0, double sizeX, double y0, double sizeY, double slopeDeg, double depth) {
  GridSpec s;
  s.dx = 0.1;
  s.nx = static_cast<int>(std::lround(sizeX / s.dx));
  s.ny = static_cast<int>(std::lround(sizeY / s.dx));
  s.x0 = x0;
  s.y0 = y0;
  std::vector<double> surface(static_cast<std::size_t>(s.nx) * s.ny), bedrock(surface.size());
  const double rise = std::tan(slopeDeg * 3.14159265358979323846 / 180.0);
  for (int j = 0; j < s.ny; ++j)
    for (int i = 0; i < s.nx; ++i) {
      const double z = rise * (x0 + (i + 0.5) * s.dx);
      surface[j * s.nx + i] = z;
      bedrock[j * s.nx + i] = z - depth;
    }
  return HeightGrid(s, surface, bedrock, 1800.0);
}

soil::SoilSettings soilWithKphiScale(double scale) {
  soil::SoilSettings soil;
  soil.bekker.kphi *= scale;
  return soil;
}

struct Drive {
  Dozer dozer;
  HeightGrid grid;
  MassLedger ledger;
  Controls controls;
  DozerSettings settings;
  Drive(const DozerSettings& s, const soil::SoilSettings& soil, HeightGrid g)
      : dozer(s, soil, g), grid(std::move(g)), settings(s) {
    ledger.initialMass = grid.totalMass();
  }
  void step(const KeyState& keys, double h) {
    vehicle::updateControls(controls, keys, settings, h);
    dozer.advance(h, kMaxSubstep, controls, grid, ledger);
  }
  // Lowest soil surface and track bottom relative to bedrock (m, negative = below).
  double worstBelowBedrock() const {
    double worst = -1e300;
    for (int j = 0; j < grid.ny(); ++j)
      for (int i = 0; i < grid.nx(); ++i) worst = std::max(worst, grid.bedrock(i, j) - grid.height(i, j));
    return worst;
  }
};

KeyState keys(const std::string& held) {
  KeyState k;
  for (char c : held) {
    k.forward |= c == 'W';
    k.backward |= c == 'S';
    k.left |= c == 'A';
    k.right |= c == 'D';
    k.bladeUp |= c == 'Q';
    k.bladeDown |= c == 'E';
    k.brake |= c == ' ';
  }
  return k;
}
}  // namespace

TEST(Dozer, FullThrottleReachesBeltSpeedOnHardGround) {
  const DozerSettings s;
  Drive d(s, soilWithKphiScale(100.0), makeGrid(-5.0, 35.0, -5.0, 10.0, 0.0, 2.0));
  const double h = 1.0 / 60.0;
  double speed = 0.0, slip = 0.0;
  const int steps = 360, averaged = 30;
  for (int n = 0; n < steps; ++n) {
    d.step(keys("W"), h);
    ASSERT_TRUE(d.dozer.finite()) << "step " << n;
    if (n >= steps - averaged) {
      speed += d.dozer.telemetry().forwardSpeed / averaged;
      slip += 0.5 * (d.dozer.telemetry().tracks[0].slip + d.dozer.telemetry().tracks[1].slip) / averaged;
    }
  }
  const vehicle::DozerTelemetry t = d.dozer.telemetry();
  std::printf(
      "[speed] after 6 s of W: ground %.4f m/s (commanded %.2f), belts %.4f / %.4f m/s, "
      "slip %.4f, sinkage %.5f m, substeps %d\n",
      speed, s.maxBeltSpeed, t.tracks[0].beltSpeed, t.tracks[1].beltSpeed, slip, t.tracks[0].meanSinkage,
      t.substeps);
  EXPECT_NEAR(speed, s.maxBeltSpeed, 0.05 * s.maxBeltSpeed);
  EXPECT_NEAR(t.heading, 0.0, 0.01) << "straight ahead";
}

TEST(Dozer, SteeringLeftTurnsCounterClockwiseAndRightClockwise) {
  const DozerSettings s;
  const double h = 1.0 / 60.0;
  const struct {
    const char* held;
    double sign;
  } cases[] = {{"WA", 1.0}, {"WD", -1.0}, {"A", 1.0}, {"D", -1.0}};
  for (const auto& c : cases) {
    Drive d(s, soilWithKphiScale(100.0), makeGrid(-12.0, 24.0, -12.0, 24.0, 0.0, 2.0));
    double yawRate = 0.0, moment = 0.0;
    for (int n = 0; n < 180; ++n) {
      d.step(keys(c.held), h);
      const vehicle::DozerTelemetry t = d.dozer.telemetry();
      if (n >= 150) {
        yawRate += t.yawRate / 30.0;
        moment += 0.5 * s.trackGauge * (t.tracks[1].shearForce - t.tracks[0].shearForce) / 30.0;
      }
    }
    const vehicle::DozerTelemetry t = d.dozer.telemetry();
    // Printed, not asserted (measured on kphi x100): yaw rate 0.65 (W+A) and 0.68 (pivot) of the
    // kinematic (v_r - v_l) / gauge, i.e. a track slip of about a third; the thrust couple is 0.65
    // (W+A) and 0.28 (pivot) of Steeds' moment below, so the lateral resistance is well short of
    // full mobilisation mu_t p everywhere; which of the two is right is not settled.
    // Steeds / Wong: the moment of turning resistance of two tracks under uniform pressure whose
    // lateral shear is fully mobilised is M_r = mu_t W L / 4, mu_t = tan(phi) + c A / W.
    const soil::BekkerParams bk = soilWithKphiScale(100.0).bekker;
    const double weight = d.dozer.totalMass() * 9.81;
    const double muT = std::tan(bk.frictionAngleDeg * 3.14159265358979323846 / 180.0) +
                       bk.cohesion * 2.0 * s.trackLength * s.trackWidth / weight;
    const double steeds = muT * weight * s.trackLength / 4.0;
    const double kinematic = (t.tracks[1].beltSpeed - t.tracks[0].beltSpeed) / s.trackGauge;
    std::printf(
        "[steer] %-2s yaw rate %+.4f rad/s (kinematic %+.4f, ratio %.3f), heading %+.3f rad "
        "after 3 s, belts %+.3f / %+.3f m/s, thrust moment %+.0f N m (Steeds %.0f, ratio %.3f)\n",
        c.held, yawRate, kinematic, yawRate / kinematic, t.heading, t.tracks[0].beltSpeed,
        t.tracks[1].beltSpeed, moment, steeds, std::fabs(moment) / steeds);
    EXPECT_GT(c.sign * yawRate, 0.05) << c.held;
  }
}

TEST(Dozer, BladeFollowsLiftCommandAndStopsAtItsLimits) {
  const DozerSettings s;
  Drive d(s, soilWithKphiScale(100.0), makeGrid(-6.0, 12.0, -6.0, 12.0, 0.0, 2.0));
  const double h = 1.0 / 60.0;
  const double start = d.dozer.telemetry().bladeEdgeRelative;
  // Up: Q until well past the travel time, then down with E.
  double prev = start, peakSpeed = 0.0, highest = -1e9;
  for (int n = 0; n < 360; ++n) {
    d.step(keys("Q"), h);
    const double e = d.dozer.telemetry().bladeEdgeRelative;
    peakSpeed = std::max(peakSpeed, (e - prev) / h);
    highest = std::max(highest, e);
    prev = e;
  }
  const double top = d.dozer.telemetry().bladeEdgeRelative;
  double lowest = 1e9, peakDown = 0.0;
  for (int n = 0; n < 480; ++n) {
    d.step(keys("E"), h);
    const double e = d.dozer.telemetry().bladeEdgeRelative;
    peakDown = std::max(peakDown, (prev - e) / h);
    lowest = std::min(lowest, e);
    prev = e;
  }
  const double bottom = d.dozer.telemetry().bladeEdgeRelative;
  std::printf(
      "[blade] start %.4f m; Q: top %.4f m (limit %.2f), peak speed %.4f m/s; E: bottom "
      "%.4f m (limit %.2f), peak speed %.4f m/s (setting %.2f)\n",
      start, top, s.bladeMaxHeight, peakSpeed, bottom, s.bladeMinHeight, peakDown, s.bladeLiftSpeed);
  EXPECT_NEAR(top, s.bladeMaxHeight, 0.01);
  EXPECT_LT(highest, s.bladeMaxHeight + 0.01);
  EXPECT_NEAR(bottom, s.bladeMinHeight, 0.01);
  EXPECT_GT(lowest, s.bladeMinHeight - 0.01);
  EXPECT_NEAR(peakSpeed, s.bladeLiftSpeed, 0.05 * s.bladeLiftSpeed);
  EXPECT_NEAR(peakDown, s.bladeLiftSpeed, 0.05 * s.bladeLiftSpeed);
}

TEST(Dozer, SameInputsGiveTheSameStateHash) {
  const DozerSettings s;
  auto run = [&s]() {
    Drive d(s, soil::SoilSettings{}, makeGrid(-6.0, 16.0, -6.0, 12.0, 0.0, 2.0));
    for (int n = 0; n < 120; ++n) d.step(keys(n < 60 ? "WAQ" : "WE"), 1.0 / 60.0);
    return std::make_pair(d.dozer.stateHash(), d.grid.hash());
  };
  const auto a = run(), b = run();
  EXPECT_EQ(a.first, b.first);
  EXPECT_EQ(a.second, b.second);
}

namespace {
struct MatrixRow {
  std::string name;
  double kphiScale, h, slopeDeg;
};

struct MatrixResult {
  bool finite = true;
  double firstAmplitude = 0.0, lastAmplitude = 0.0;  // m/s, peak-to-peak chassis v_z
  double worstBelowBedrock = 0.0;                    // m
  double trackBelowBedrock = 0.0;                    // m, deepest track bottom below bedrock
  double speed = 0.0, sinkage = 0.0, drift = 0.0;
  int substeps = 0;
};

MatrixResult runMatrixRow(const MatrixRow& row, double duration) {
  DozerSettings s;
  Drive d(s, soilWithKphiScale(row.kphiScale), makeGrid(-6.0, 24.0, -6.0, 12.0, row.slopeDeg, 2.0));
  const int steps = static_cast<int>(std::lround(duration / row.h));
  const int window = static_cast<int>(std::lround(1.0 / row.h));
  MatrixResult out;
  double firstMin = 1e300, firstMax = -1e300, lastMin = 1e300, lastMax = -1e300;
  for (int n = 0; n < steps && out.finite; ++n) {
    d.step(keys("W"), row.h);
    out.finite = d.dozer.finite();
    const vehicle::DozerTelemetry t = d.dozer.telemetry();
    // v_z along the slope's normal removes the steady climb on the slope.
    const double rise = std::tan(row.slopeDeg * 3.14159265358979323846 / 180.0);
    const double vn = (t.velocity.z() - rise * t.velocity.x()) / std::sqrt(1.0 + rise * rise);
    if (n < window) {
      firstMin = std::min(firstMin, vn);
      firstMax = std::max(firstMax, vn);
    }
    if (n >= steps - window) {
      lastMin = std::min(lastMin, vn);
      lastMax = std::max(lastMax, vn);
    }
    for (const vehicle::BodyBox& b : d.dozer.bodyBoxes()) {
      if (b.part != vehicle::BodyBox::Part::Track) continue;
      const Eigen::Vector3d bottom = b.pose * Eigen::Vector3d(0.0, 0.0, -b.halfExtents.z());
      out.trackBelowBedrock =
          std::max(out.trackBelowBedrock, d.grid.bedrockHeightAt(bottom.x(), bottom.y()) - bottom.z());
    }
    out.speed = t.forwardSpeed;
    out.sinkage = 0.5 * (t.tracks[0].meanSinkage + t.tracks[1].meanSinkage);
    out.substeps = t.substeps;
  }
  out.firstAmplitude = firstMax - firstMin;
  out.lastAmplitude = lastMax - lastMin;
  out.worstBelowBedrock = d.worstBelowBedrock();
  out.drift = d.ledger.drift(d.grid.totalMass());
  return out;
}
}  // namespace

TEST(Dozer, StabilityMatrix) {
  std::vector<MatrixRow> rows;
  // kphi from x0.01 (a swamp: the dozer sinks to the 2 m bedrock) to x100 (near rigid). Every
  // stiffness at the scene's h = 1/60; the steps 1/30 and 1/1000 at the extremes and the default.
  for (double k : {0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 100.0})
    for (double h : {1.0 / 30.0, 1.0 / 60.0, 1.0 / 1000.0}) {
      const bool extreme = k == 0.01 || k == 1.0 || k == 100.0;
      if (!extreme && h != 1.0 / 60.0) continue;
      char name[64];
      std::snprintf(name, sizeof name, "kphi x%g, h 1/%.0f", k, 1.0 / h);
      rows.push_back({name, k, h, 0.0});
    }
  rows.push_back({"15 deg slope, h 1/60", 1.0, 1.0 / 60.0, 15.0});
  rows.push_back({"15 deg slope, h 1/30", 1.0, 1.0 / 30.0, 15.0});
  const double duration = 3.0;
  std::printf("\n%-24s %4s %7s %11s %11s %9s %9s %10s %9s %10s\n", "case", "sub", "finite", "vz p2p 1st",
              "vz p2p last", "speed", "sinkage", "soil<bed", "trk<bed", "mass drift");
  for (const MatrixRow& row : rows) {
    const MatrixResult r = runMatrixRow(row, duration);
    std::printf("%-24s %4d %7s %9.5f   %9.5f   %7.3f   %7.4f   %8.1e   %7.1e   %8.1e\n", row.name.c_str(),
                r.substeps, r.finite ? "yes" : "NO", r.firstAmplitude, r.lastAmplitude, r.speed, r.sinkage,
                r.worstBelowBedrock, r.trackBelowBedrock, r.drift);
    EXPECT_TRUE(r.finite) << row.name;
    // No growing oscillation: the heave in the last second is no larger than during the start.
    // Not on the soft soils x0.03 and x0.1 above bedrock: the dozer sinks 0.15-0.45 m, the rut's
    // leading wall and the thrust then pitch it over, and the model has no belly or track-frame
    // contact that would catch it (docs/physics.md, "Tracks on soil"). What it guarantees there,
    // and asserted below, is finite state, exact mass and nothing below bedrock.
    const bool beyondEnvelope = row.slopeDeg == 0.0 && (row.kphiScale == 0.03 || row.kphiScale == 0.1);
    if (beyondEnvelope)
      std::printf("  note: %s lies beyond the envelope (pitches over on soft soil); heave not asserted\n",
                  row.name.c_str());
    else
      EXPECT_LE(r.lastAmplitude, std::max(r.firstAmplitude, 1e-3)) << row.name;
    EXPECT_LE(r.worstBelowBedrock, 0.0) << row.name;
    // A track bottom may enter the bedrock only by the penalty's elastic deflection (~0.2 mm).
    EXPECT_LT(r.trackBelowBedrock, 2e-3) << row.name;
    EXPECT_LT(std::fabs(r.drift), 1e-12) << row.name;
  }
}

namespace {
// Runs W on a flat or sloped grid for `duration` s; returns the series of forward speed, mean
// slip, mean sinkage and summed longitudinal soil shear (thrust) per step.
// rut: mean plastic sinkage (Bekker reference minus surface, m) of the cells under the two tracks
// that the tracks' rear ends passed during the last second.
struct Series {
  std::vector<double> speed, slip, sinkage, thrust;
  double rut = 0.0;
};
Series driveStraight(double kphiScale, double slopeDeg, double depth, double duration, double h) {
  DozerSettings s;
  Drive d(s, soilWithKphiScale(kphiScale), makeGrid(-6.0, 36.0, -6.0, 12.0, slopeDeg, depth));
  Series out;
  double xSecondAgo = 0.0;
  const int steps = static_cast<int>(std::lround(duration / h));
  for (int n = 0; n < steps; ++n) {
    d.step(keys("W"), h);
    const vehicle::DozerTelemetry t = d.dozer.telemetry();
    out.speed.push_back(t.forwardSpeed);
    out.slip.push_back(0.5 * (t.tracks[0].slip + t.tracks[1].slip));
    out.sinkage.push_back(0.5 * (t.tracks[0].meanSinkage + t.tracks[1].meanSinkage));
    out.thrust.push_back(t.tracks[0].shearForce + t.tracks[1].shearForce);
    if (n == steps - static_cast<int>(std::lround(1.0 / h)) - 1) xSecondAgo = t.position.x();
  }
  const double xEnd = d.dozer.telemetry().position.x();
  double sum = 0.0;
  int cells = 0;
  for (double side : {0.5 * s.trackGauge, -0.5 * s.trackGauge})
    for (int j = 0; j < d.grid.ny(); ++j)
      for (int i = 0; i < d.grid.nx(); ++i) {
        const Eigen::Vector2d c = d.grid.cellCenter(i, j);
        if (std::fabs(c.y() - side) > 0.5 * s.trackWidth) continue;
        if (c.x() < xSecondAgo - 0.5 * s.trackLength || c.x() > xEnd - 0.5 * s.trackLength) continue;
        sum += d.grid.bekkerReference(i, j) - d.grid.height(i, j);
        ++cells;
      }
  out.rut = cells > 0 ? sum / cells : 0.0;
  return out;
}
double peakToPeak(const std::vector<double>& v, std::size_t from, std::size_t to) {
  const auto [lo, hi] = std::minmax_element(v.begin() + from, v.begin() + to);
  return *hi - *lo;
}
double mean(const std::vector<double>& v, std::size_t from, std::size_t to) {
  double sum = 0.0;
  for (std::size_t k = from; k < to; ++k) sum += v[k];
  return sum / static_cast<double>(to - from);
}
}  // namespace

TEST(Dozer, SpeedOscillationAtConstantBeltSpeedDies) {
  const double h = 1.0 / 60.0;
  const Series r = driveStraight(1.0, 0.0, 2.0, 6.0, h);
  const std::size_t second = static_cast<std::size_t>(std::lround(1.0 / h));
  // The belts reach 2.9 m/s at about 1.1 s; the first window starts there.
  const double first =
      peakToPeak(r.speed, static_cast<std::size_t>(1.2 / h), static_cast<std::size_t>(2.2 / h));
  const double last = peakToPeak(r.speed, r.speed.size() - second, r.speed.size());
  const double speed = mean(r.speed, r.speed.size() - second, r.speed.size());
  std::printf("[ring] ground speed p2p %.4f m/s in 1.2-2.2 s, %.4f m/s in the last second (mean %.4f m/s)\n",
              first, last, speed);
  EXPECT_LT(last, 0.01 * speed);
  EXPECT_LT(last, 0.5 * first);
}

TEST(Dozer, ClimbsFifteenDegreesAtSmallSlip) {
  // Wong: the thrust needed, W sin 15 = 0.26 W, is half of what the soil offers,
  // c A + W cos 15 tan 28 = 0.52 W: the steady slip is a few percent, the sinkage the flat one.
  const double h = 1.0 / 60.0;
  const Series slope = driveStraight(1.0, 15.0, 2.0, 5.0, h);
  const Series flat = driveStraight(1.0, 0.0, 2.0, 5.0, h);
  const std::size_t n = slope.speed.size(), half = static_cast<std::size_t>(std::lround(0.5 / h));
  const double slip = mean(slope.slip, n - half, n), speed = mean(slope.speed, n - half, n);
  const double sink = mean(slope.sinkage, n - half, n), sinkFlat = mean(flat.sinkage, n - half, n);
  std::printf("[slope] 15 deg: speed %.3f m/s, slip %.4f, sinkage %.4f m (flat %.4f m, ratio %.3f)\n", speed,
              slip, sink, sinkFlat, sink / sinkFlat);
  EXPECT_LT(slip, 0.2);
  EXPECT_GT(sink / sinkFlat, 0.67);
  EXPECT_LT(sink / sinkFlat, 1.5);
}

TEST(Dozer, CompactionResistanceOnSoftSoilIsBekkers) {
  // Soft soil (kphi x 0.3) on 4 m of depth, so that the rut stays within what compaction can
  // take. At constant speed on flat ground the thrust balances the motion resistance, and by
  // Bekker's own derivation that is the plastic work of making the rut per metre travelled:
  // R_c = b (kc / b + kphi) z^(n+1) / (n+1) per track, for the rut depth z left in the grid
  // behind the tracks (measured over the cells their rear ends passed in the last second).
  // Tolerance 15 %: the thrust is averaged over a second of belt-speed ripple, and the rut is
  // the plastic sinkage, short of the plate's depth under load by the elastic deflection p / k_e
  // (0.1 mm of ~0.2 m, negligible); what remains is the rut's unevenness across the cells.
  const double h = 1.0 / 60.0;
  const Series r = driveStraight(0.3, 0.0, 4.0, 6.0, h);
  const std::size_t n = r.speed.size(), second = static_cast<std::size_t>(std::lround(1.0 / h));
  const double thrust = mean(r.thrust, n - second, n), z = mean(r.sinkage, n - second, n);
  const soil::SoilSettings soil = soilWithKphiScale(0.3);
  const DozerSettings s;
  const double b = s.trackWidth, k = soil.bekker.kc / b + soil.bekker.kphi;
  const double bekker = 2.0 * b * k * std::pow(r.rut, soil.bekker.n + 1.0) / (soil.bekker.n + 1.0);
  std::printf(
      "[resist] soft soil: mean sinkage %.4f m, rut %.4f m, thrust at constant speed %.0f N, "
      "Bekker R_c %.0f N (ratio %.3f), speed %.3f m/s\n",
      z, r.rut, thrust, bekker, thrust / bekker, mean(r.speed, n - second, n));
  EXPECT_NEAR(thrust / bekker, 1.0, 0.15);
}

// A stall is where the load reaches the thrust the soil can give. At full throttle the dozer
// drives into a stiff wall (a spring of 2 MN/m with a critical dashpot on the chassis, closing
// only) until its tracks reach full slip; the wall's force then is the stall load. Its oracle is
// Wong's thrust at that slip, (A c + W cos(theta) tan(phi)) (1 - K / (i L) (1 - exp(-i L / K)))
// per track (Janosi-Hanamoto at full slip), less the resistances at the stall: the grade
// W sin(theta) and the compaction resistance, nil at a standstill (the rut is made, nothing more
// is pressed). Three operating points: flat dry sand, a 10 degree slope of it, and a cohesive
// soil on the flat (c = 5 kPa, phi = 20 degrees, Bekker's moduli of the sand).
TEST(Dozer, StallsWhereTheLoadReachesJanosiHanamotosThrustLessTheResistances) {
  const DozerSettings s;
  const double h = 1.0 / 60.0, deg = 3.14159265358979323846 / 180.0;
  struct Case {
    const char* name;
    double cohesion, phiDeg, slopeDeg;
  };
  for (const Case& c : {Case{"flat", 1.04e3, 28.0, 0.0}, Case{"10 deg", 1.04e3, 28.0, 10.0},
                        Case{"cohesive", 5e3, 20.0, 0.0}}) {
    soil::SoilSettings soil;
    soil.bekker.cohesion = c.cohesion;
    soil.bekker.frictionAngleDeg = c.phiDeg;
    Drive d(s, soil, makeGrid(-6.0, 30.0, -5.0, 10.0, c.slopeDeg, 2.0));
    const double k = 2e6, damping = 2.0 * std::sqrt(k * d.dozer.totalMass());
    Eigen::Vector3d start = Eigen::Vector3d::Zero(), ahead = Eigen::Vector3d::UnitX();
    std::vector<soil::ToolLoad> loads(3);
    const int steps = 360, last = 60;
    double load = 0.0, slip = 0.0;
    for (int n = 0; n < steps; ++n) {
      const vehicle::DozerTelemetry t = d.dozer.telemetry();
      if (n == 0) {
        start = t.position;
        ahead = Eigen::Vector3d(std::cos(c.slopeDeg * deg), 0.0, std::sin(c.slopeDeg * deg));
      }
      const double into = (t.position - start).dot(ahead), closing = t.velocity.dot(ahead);
      const double wall = std::max(0.0, k * into + damping * closing) * (into > 0.0 ? 1.0 : 0.0);
      loads[0].force = -wall * ahead;
      d.dozer.setHullLoads(loads);
      d.step(keys("W"), h);
      if (n >= steps - last) {
        load += wall / last;
        slip += 0.5 * (t.tracks[0].slip + t.tracks[1].slip) / last;
      }
    }
    const double w = d.dozer.totalMass() * soil::kGravity, theta = c.slopeDeg * deg;
    const double thrust = 2.0 * soil::wongThrust(soil.bekker, s.trackLength, s.trackWidth,
                                                 0.5 * w * std::cos(theta), std::max(slip, 1e-3));
    const double limit = thrust - w * std::sin(theta);
    const vehicle::TractionBudget b = d.dozer.telemetry().budget;
    std::printf(
        "[stall %s] slip %.3f: wall load %.1f kN; Wong's thrust %.1f kN less the grade %.1f kN = %.1f kN "
        "(ratio %.3f); budget thrust %.1f compaction %.1f bulldozing %.1f grade %.1f kN (pitch %.1f deg)\n",
        c.name, slip, load / 1e3, thrust / 1e3, w * std::sin(theta) / 1e3, limit / 1e3, load / limit,
        b.thrust / 1e3, b.compaction / 1e3, b.bulldozing / 1e3, b.grade / 1e3, std::asin(-b.grade / w) / deg);
    EXPECT_GT(slip, 0.9) << c.name;
    EXPECT_NEAR(load / limit, 1.0, 0.10) << c.name;
  }
}

// The hull as DEM tools: hullTools() are the chassis and track boxes of bodyBoxes() moving with
// their bodies (a box corner's velocity is the finite difference of its position over a step),
// and a load set with setHullLoads() acts on the body: at a steady top speed on hard ground the
// tracks' thrust grows by exactly the horizontal load on the chassis (the force balance along x).
TEST(Dozer, HullToolsMoveWithTheirBodiesAndTheirLoadsActOnThem) {
  const DozerSettings s;
  const double h = 1.0 / 60.0;
  auto steadyThrust = [&](double load) {
    Drive d(s, soilWithKphiScale(100.0), makeGrid(-5.0, 60.0, -5.0, 10.0, 0.0, 2.0));
    std::vector<soil::ToolLoad> loads(3);
    loads[0].force = Eigen::Vector3d(-load, 0.0, 0.0);
    double thrust = 0.0;
    const int steps = 480, averaged = 60;
    for (int n = 0; n < steps; ++n) {
      d.dozer.setHullLoads(loads);
      const std::vector<soil::ToolShape> before = d.dozer.hullTools();
      d.step(keys("W"), h);
      if (n == 120) {  // accelerating: a corner of each box moves as its tool's velocity says
        const std::vector<soil::ToolShape> after = d.dozer.hullTools();
        const std::vector<vehicle::BodyBox> boxes = d.dozer.bodyBoxes();
        for (int k = 0; k < 3; ++k) {
          const Eigen::Vector3d corner = before[k].halfExtents;
          const Eigen::Vector3d p0 = before[k].pose * corner, p1 = after[k].pose * corner;
          const Eigen::Vector3d v0 = before[k].velocityAt(p0), v1 = after[k].velocityAt(p1);
          EXPECT_LE(((p1 - p0) / h - 0.5 * (v0 + v1)).norm(), 0.01 * v1.norm()) << "box " << k;
          EXPECT_LE((after[k].pose.matrix() - boxes[k].pose.matrix()).norm(), 1e-12) << "box " << k;
          EXPECT_FALSE(after[k].cuts);
        }
      }
      if (n >= steps - averaged)
        for (const vehicle::TrackTelemetry& t : d.dozer.telemetry().tracks) thrust += t.shearForce / averaged;
    }
    return thrust;
  };
  const double free = steadyThrust(0.0), loaded = steadyThrust(40000.0);
  std::printf("[hull] steady thrust %.1f N free, %.1f N with 40 kN on the chassis: +%.1f N\n", free, loaded,
              loaded - free);
  EXPECT_NEAR(loaded - free, 40000.0, 0.005 * 40000.0);
}

// Released keys stop the belts, and a machine that spun its tracks at full slip comes to rest
// where it is: pushed against a load larger than the soil's thrust (the blade stalled in a berm)
// at full throttle, forward or in reverse, then the keys and the load let go. The shear the soil
// stored unloads elastically within its modulus K (2 cm), so the machine moves no more than a
// few K; before, the belts spun up to 3.45 m/s after release and the stored shear pushed the
// machine along for as long as the slip had lasted.
TEST(Dozer, BeltsStopAndTheMachineRestsWhenTheKeysAreReleased) {
  const DozerSettings s;
  for (const char* key : {"W", "S"}) {
    Drive d(s, soil::SoilSettings{}, makeGrid(-10.0, 20.0, -5.0, 10.0, 0.0, 2.0));
    const double h = 1.0 / 60.0, sign = key[0] == 'W' ? 1.0 : -1.0;
    // A wall of 250 kN, above the ~107 kN thrust limit: as the blade's soil load does, it resists
    // the travel into it and fades below 0.05 m/s of it, so it never pushes the machine away.
    std::vector<soil::ToolLoad> loads(3);
    for (int n = 0; n < 180; ++n) {
      const double into = sign * d.dozer.telemetry().forwardSpeed;
      loads[0].force = Eigen::Vector3d(-sign * 250e3 * std::clamp(into / 0.05, 0.0, 1.0), 0.0, 0.0);
      d.dozer.setHullLoads(loads);
      d.step(keys(key), h);
    }
    const vehicle::DozerTelemetry spun = d.dozer.telemetry();
    d.dozer.setHullLoads(std::vector<soil::ToolLoad>(3));
    double worstBelt = 0.0, beltRun = 0.0;  // m/s after 1 s; m the belts ran after release
    Eigen::Vector3d released = spun.position;
    for (int n = 0; n < 240; ++n) {
      d.step(keys(""), h);
      const vehicle::DozerTelemetry t = d.dozer.telemetry();
      beltRun += 0.5 * (std::fabs(t.tracks[0].beltSpeed) + std::fabs(t.tracks[1].beltSpeed)) * h;
      if (n == 59) released = t.position;
      if (n >= 60)
        for (const vehicle::TrackTelemetry& tr : t.tracks)
          worstBelt = std::max(worstBelt, std::fabs(tr.beltSpeed));
    }
    const vehicle::DozerTelemetry rest = d.dozer.telemetry();
    const double moved = (rest.position - spun.position).head<2>().norm();
    const double after = (rest.position - released).head<2>().norm();
    std::printf(
        "[release %s] slip %.3f %.3f at release; belts after 1 s <= %.2e m/s; moved %.4f m while "
        "the belts ran down %.4f m (%.4f m in the last 3 s), speed %.2e m/s\n",
        key, spun.tracks[0].slip, spun.tracks[1].slip, worstBelt, moved, beltRun, after, rest.forwardSpeed);
    EXPECT_GT(std::fabs(spun.tracks[0].slip), 0.9) << key;
    EXPECT_LT(worstBelt, 1e-3) << key;
    // The machine goes no further than its belts ran while the drive was cut, plus a few K.
    EXPECT_LT(moved, beltRun + 5.0 * soil::BekkerParams{}.shearModulusK) << key;
    EXPECT_LT(after, 0.01) << key;
    EXPECT_LT(std::fabs(rest.forwardSpeed), 1e-3) << key;
  }
}

// The blade's depth hold (a replay's HOLD) works as grade control: the cutting edge stays at the
// asked depth below the ground over 10 m of cutting, on flat ground and up and down a 5 degree
// slope, with the grid-mode excavation cutting and pushing the berm (the load pitches the machine
// and its tracks run into the cut), at THROTTLE 0.5 (1.45 m/s, a dozing speed). Oracle: the
// ground as it was, z = x tan(slope), under the edge, minus the depth; allowed 2 cm, once the
// edge has reached the depth (after 3 m). (At full throttle, 2.9 m/s, the edge dips up to 4 cm
// where the machine tips into its own cut: the lift's 0.35 m/s cannot follow. At 0.15 m the
// berm grows past the thrust the soil gives within 10 m and the machine stalls.)
TEST(Dozer, DepthHoldKeepsTheEdgeAtItsDepthOnFlatGroundAndOnASlope) {
  const DozerSettings s;
  for (double slopeDeg : {0.0, 5.0, -5.0})
    for (double depth : {0.05, 0.1}) {
      Drive d(s, soil::SoilSettings{}, makeGrid(-6.0, 30.0, -5.0, 10.0, slopeDeg, 2.0));
      soil::GridExcavator excavator(soil::SoilSettings{});
      const double h = 1.0 / 60.0, rise = std::tan(slopeDeg * 3.14159265358979323846 / 180.0);
      vehicle::OperatorInput in;
      in.throttle = 0.5;  // 1.45 m/s, a dozing speed
      in.holdDepth = depth;
      double worst = 0.0, startX = 0.0, meanErr = 0.0, travelled = 0.0;
      int samples = 0;
      for (int n = 0; n < 1200 && travelled < 13.0; ++n) {
        vehicle::updateControls(d.controls, in, s, h);
        d.dozer.advance(h, kMaxSubstep, d.controls, d.grid, d.ledger);
        const soil::ToolShape blade = d.dozer.bladeTool();
        const soil::ExcavationStep cut = excavator.step(blade, d.grid, d.ledger, h);
        d.dozer.setBladeLoad(cut.load);
        const Eigen::Vector3d edge =
            blade.pose * Eigen::Vector3d(blade.halfExtents.x(), 0.0, -blade.halfExtents.z());
        if (n == 0) startX = edge.x();
        travelled = edge.x() - startX;
        if (travelled < 3.0) continue;
        const double err = edge.z() - (rise * edge.x() - depth);
        worst = std::max(worst, std::fabs(err));
        meanErr += err;
        ++samples;
      }
      std::printf(
          "[hold] slope %+.0f deg, depth %.2f m: over %.1f m, edge error mean %+.4f m, worst %.4f m "
          "(%d steps), speed %.2f m/s\n",
          slopeDeg, depth, travelled - 3.0, meanErr / std::max(samples, 1), worst, samples,
          d.dozer.telemetry().forwardSpeed);
      EXPECT_GE(travelled, 13.0) << slopeDeg << " " << depth;
      EXPECT_LT(worst, 0.02) << slopeDeg << " " << depth;
    }
}

// Out of the trap it digs: held by a wall it cannot push (250 kN, above the soil's thrust) at full
// throttle for 6 s, the dozer spins its tracks at full slip in place; then, blade carried, full
// reverse backs it out of that slip pit. The oracle is Wong's traction: on open ground behind it
// the soil gives the full-slip thrust c A + W tan(phi) (0.54 W), and reversing needs only the
// compaction resistance of its own rut, so a real 20 t crawler on dry sand backs out at a small
// slip. (Before the shear unloaded elastically, the forward shear stored in the pit held it.)
TEST(Dozer, BacksOutOfAPitItDugAtFullSlip) {
  const DozerSettings s;
  const double h = 1.0 / 60.0;
  Drive d(s, soil::SoilSettings{}, makeGrid(-14.0, 28.0, -5.0, 10.0, 0.0, 2.0));
  std::vector<soil::ToolLoad> loads(3);
  for (int n = 0; n < 360; ++n) {
    const double into = d.dozer.telemetry().forwardSpeed;
    loads[0].force = Eigen::Vector3d(-250e3 * std::clamp(into / 0.05, 0.0, 1.0), 0.0, 0.0);
    d.dozer.setHullLoads(loads);
    d.step(keys("W"), h);
  }
  const vehicle::DozerTelemetry dug = d.dozer.telemetry();
  d.dozer.setHullLoads(std::vector<soil::ToolLoad>(3));
  double slipSum = 0.0;
  for (int n = 0; n < 240; ++n) {
    d.step(keys("S"), h);
    if (n >= 180)
      slipSum += 0.5 * (d.dozer.telemetry().tracks[0].slip + d.dozer.telemetry().tracks[1].slip) / 60.0;
  }
  const vehicle::DozerTelemetry out = d.dozer.telemetry();
  std::printf(
      "[slip pit] after 6 s at slip %.3f: sinkage %.3f m, at x %.3f; 4 s of reverse: x %.3f, "
      "speed %.2f m/s, slip %.3f in the last second\n",
      dug.tracks[0].slip, dug.tracks[0].meanSinkage, dug.position.x(), out.position.x(), out.forwardSpeed,
      slipSum);
  EXPECT_GT(dug.tracks[0].slip, 0.9);
  EXPECT_LT(out.position.x(), dug.position.x() - 6.0);
  EXPECT_LT(slipSum, 0.2);
}

// The traction budget adds up: along the heading, the tracks' thrust, compaction and bulldozing
// resistance, grade, the blade's and the hull's loads and the inertia term sum to zero (Newton's
// second law for the four bodies; the joints' forces are internal). Over a push (grid-mode cut at
// a 0.1 m depth hold), a stall (full throttle into a 250 kN wall) and a climb (15 degrees), every
// step's sum stays within 2% of the step's largest term.
TEST(Dozer, TractionBudgetSumsToZero) {
  const DozerSettings s;
  const double h = 1.0 / 60.0;
  struct Case {
    const char* name;
    double slopeDeg;
    bool cut, wall;
  };
  for (const Case& c :
       {Case{"push", 0.0, true, false}, Case{"stall", 0.0, false, true}, Case{"climb", 15.0, false, false}}) {
    Drive d(s, soil::SoilSettings{}, makeGrid(-6.0, 30.0, -5.0, 10.0, c.slopeDeg, 2.0));
    soil::GridExcavator excavator(soil::SoilSettings{});
    vehicle::OperatorInput in;
    in.keys.forward = true;
    if (c.cut) in.holdDepth = 0.1;
    std::vector<soil::ToolLoad> loads(3);
    double worst = 0.0, largestSeen = 0.0;
    vehicle::TractionBudget mean;
    const int steps = 300;
    for (int n = 0; n < steps; ++n) {
      if (c.wall) {
        const double into = d.dozer.telemetry().forwardSpeed;
        loads[0].force = Eigen::Vector3d(-250e3 * std::clamp(into / 0.05, 0.0, 1.0), 0.0, 0.0);
        d.dozer.setHullLoads(loads);
      }
      vehicle::updateControls(d.controls, in, s, h);
      d.dozer.advance(h, kMaxSubstep, d.controls, d.grid, d.ledger);
      if (c.cut) d.dozer.setBladeLoad(excavator.step(d.dozer.bladeTool(), d.grid, d.ledger, h).load);
      const vehicle::TractionBudget b = d.dozer.telemetry().budget;
      const double largest =
          std::max({std::fabs(b.thrust), std::fabs(b.compaction), std::fabs(b.bulldozing), std::fabs(b.grade),
                    std::fabs(b.blade), std::fabs(b.hull), std::fabs(b.inertia)});
      worst = std::max(worst, std::fabs(b.residual()) / largest);
      largestSeen = std::max(largestSeen, largest);
      if (n >= steps - 60) {
        mean.thrust += b.thrust / 60;
        mean.compaction += b.compaction / 60;
        mean.bulldozing += b.bulldozing / 60;
        mean.grade += b.grade / 60;
        mean.blade += b.blade / 60;
        mean.hull += b.hull / 60;
        mean.inertia += b.inertia / 60;
      }
    }
    std::printf(
        "[budget %s] last second (kN): thrust %.1f compaction %.1f bulldozing %.1f grade %.1f "
        "blade %.1f hull %.1f inertia %.1f; worst |sum| / largest term %.2e\n",
        c.name, mean.thrust / 1e3, mean.compaction / 1e3, mean.bulldozing / 1e3, mean.grade / 1e3,
        mean.blade / 1e3, mean.hull / 1e3, mean.inertia / 1e3, worst);
    EXPECT_LT(worst, 0.02) << c.name;
    EXPECT_GT(largestSeen, 1e4) << c.name;
  }
}
