#include "soil/detail/Terramechanics.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "soil/detail/Constants.h"

namespace soil {

namespace {
// m/s, the speed scale below which slip fades to 0 (belt and ground both nearly still): where
// 1 - v / v_b would divide by a still belt. It is the resting vehicle's jitter bound that
// kWallSpeedEps uses too, well under driving speeds.
constexpr double kSlipSpeedFloor = 0.05;
// deg, plate tilt beyond which sinkage is no longer measured along the plate's normal (a track on
// its side); it only bounds the 1 / cos of the slope correction.
constexpr double kMaxTiltDeg = 75.0;
// m/s, travel speed below which the rut's leading wall is engaged only in proportion: the wall
// resists the track moving into it, not a track at rest; this is well under driving speeds and
// above a resting vehicle's jitter (the same choice as the excavation's push speed, SoilSettings.h).
constexpr double kWallSpeedEps = 0.05;

// Upward normal of a cell-centred height field at cell (i, j), from central differences
// (one-sided at the border).
template <class Field>
Eigen::Vector3d fieldNormal(const HeightGrid& grid, int i, int j, Field z) {
  const int iLo = std::max(i - 1, 0), iHi = std::min(i + 1, grid.nx() - 1);
  const int jLo = std::max(j - 1, 0), jHi = std::min(j + 1, grid.ny() - 1);
  const double dzdx = iHi > iLo ? (z(iHi, j) - z(iLo, j)) / ((iHi - iLo) * grid.dx()) : 0.0;
  const double dzdy = jHi > jLo ? (z(i, jHi) - z(i, jLo)) / ((jHi - jLo) * grid.dx()) : 0.0;
  return Eigen::Vector3d(-dzdx, -dzdy, 1.0).normalized();
}

// The terrain's normal, taken from the Bekker reference level: the surface as it stood before
// plastic sinkage. The track rests inside its own rut, whose walls would tilt the normal of the
// current surface at the contact's edges (by up to 30 degrees for a 5 cm rut on 0.1 m cells) and
// bleed off part of the support; the reference keeps the terrain's own slope and ignores the rut.
Eigen::Vector3d terrainNormal(const HeightGrid& grid, int i, int j) {
  return fieldNormal(grid, i, j, [&grid](int a, int b) { return grid.bekkerReference(a, b); });
}

Eigen::Vector3d bedrockNormal(const HeightGrid& grid, int i, int j) {
  return fieldNormal(grid, i, j, [&grid](int a, int b) { return grid.bedrock(a, b); });
}
}  // namespace

double trackSlip(double beltSpeed, double groundSpeed) {
  // Wong's slip, i = 1 - v / v_b, while the belt is the faster (driving), and his skid,
  // i = v_b / v - 1, while the ground is (braking): both are (v_b - v) / max(|v_b|, |v|), signed
  // along the faster of the two, so that reversing reads as forward does. A belt running one way
  // while the ground moves the other is full slip (+1, driving) or a full skid (-1); the scale
  // never falls below kSlipSpeedFloor, so slip goes to 0 continuously as both come to rest.
  const double scale = std::max({std::fabs(beltSpeed), std::fabs(groundSpeed), kSlipSpeedFloor});
  const double direction = std::fabs(beltSpeed) >= std::fabs(groundSpeed) ? (beltSpeed >= 0.0 ? 1.0 : -1.0)
                                                                          : (groundSpeed >= 0.0 ? 1.0 : -1.0);
  return std::clamp(direction * (beltSpeed - groundSpeed) / scale, -1.0, 1.0);
}

double bekkerSinkage(const BekkerParams& bekker, double width, double pressure) {
  if (!(pressure > 0.0)) return 0.0;
  return std::pow(pressure / (bekker.kc / width + bekker.kphi), 1.0 / bekker.n);
}

double wongThrust(const BekkerParams& bekker, double length, double width, double load, double slip) {
  if (!(slip > 0.0)) return 0.0;
  const double strength =
      width * length * bekker.cohesion + load * std::tan(degToRad(bekker.frictionAngleDeg));
  const double iL = slip * length;
  const double k = bekker.shearModulusK;
  return strength * (1.0 - k / iL * (1.0 - std::exp(-iL / k)));
}

TrackSoilContact::TrackSoilContact(const BekkerParams& bekker, const SoilMaterial& material, double length,
                                   double width, double cellSize, double supportedMass)
    : bekker_(bekker),
      material_(material),
      length_(length),
      width_(width),
      cellSize_(cellSize),
      supportedMass_(supportedMass) {
  if (!(length > 0.0) || !(width > 0.0) || !(cellSize > 0.0) || !(supportedMass > 0.0))
    throw std::invalid_argument("TrackSoilContact: length, width, cell size and mass must be > 0");
  // At least one row per cell along the track and one sub-patch per cell across it, so that no
  // cell under an axis-aligned track is skipped.
  rows_ = std::max(1, static_cast<int>(std::ceil(length / cellSize - 1e-9)));
  cols_ = std::max(1, static_cast<int>(std::ceil(width / cellSize - 1e-9)));
  rowPitch_ = length / rows_;
  colPitch_ = width / cols_;
  bekkerK_ = bekker.kc / width + bekker.kphi;
  tanPhi_ = std::tan(degToRad(bekker.frictionAngleDeg));
  // Normal damping. SCM's 3e4 Pa s/m gives a damping ratio of about 0.01 for a 10 t share of a
  // dozer on 1.5 m^2 at k_e = 4e8 Pa/m: the contact would ring at ~40 Hz. Critical damping of the
  // supported mass on the elastic stiffness k_e A is c A = 2 sqrt(k_e A m), i.e. per unit area
  // c = 2 sqrt(k_e m / A) (3.3e6 Pa s/m for the default dozer). The damper is applied implicitly
  // (see step()), so that this large coefficient cannot destabilise the explicit coupling.
  const double area = length * width;
  const double critical = 2.0 * std::sqrt(bekker.elasticStiffness * supportedMass / area);
  damping_ = std::max(bekker.damping, critical);
  // Shear radiation damping. The soil under the belt is an elastic half-space: a shear stress
  // that varies in time radiates shear waves down into it, and the surface answers with the
  // dashpot rho V_s per unit area (Lysmer & Kuhlemeyer 1969, J. Eng. Mech. Div. ASCE 95(EM4),
  // the viscous boundary; Gazetas 1991, J. Geotech. Eng. 117(9), the high-frequency horizontal
  // dashpot rho V_s A of a surface footing), with V_s = sqrt(G / rho), G = E / (2 (1 + nu)).
  // A load that travels steadily with the track (far below V_s) radiates nothing, so the dashpot
  // acts on the rate of j in the track frame, which vanishes in steady slip and leaves Wong's
  // thrust alone. For the default sand, rho V_s = 2.2e5 Pa s/m; on a 1.5 m^2 track carrying
  // 10 t it is close to critical for the mass on the Janosi spring (c + p tan(phi)) A / K.
  const double shearModulus = material.youngModulus / (2.0 * (1.0 + material.poissonRatio));
  shearDamping_ = std::sqrt(shearModulus * material.looseDensity);
  shear_.assign(rows_, Eigen::Vector2d::Zero());
  shearRate_.assign(rows_, Eigen::Vector2d::Zero());
}

double TrackSoilContact::stableSubstep(double mass) const {
  // Symplectic Euler on k = k_e A is stable for h < 2 / omega; the implicit damper keeps that
  // bound above sqrt(2) / omega whatever the damping, and the factor 1/2 leaves room for the
  // rocking modes of the vehicle, whose stiffness per inertia is of the same order.
  const double omega = std::sqrt(bekker_.elasticStiffness * length_ * width_ / mass);
  return 0.5 * 2.0 / omega;
}

void TrackSoilContact::lowerSurface(int i, int j, double drop, const Eigen::Vector3d& side, HeightGrid& grid,
                                    MassLedger& ledger) const {
  const double thickness = grid.height(i, j) - grid.bedrock(i, j);
  const double target = std::max(0.0, thickness - drop);  // soil never goes below bedrock
  const double mass = grid.mass(i, j);
  if (!(mass > 0.0)) return;
  double excess = mass;
  if (target > 0.0) {
    const double needed = mass / (target * grid.cellArea());
    const double densest = std::max(material_.maxDensity, grid.density(i, j));
    grid.compact(i, j, std::min(needed, densest));
    excess = needed <= densest ? 0.0 : mass - densest * target * grid.cellArea();
  }
  if (!(excess > 0.0)) return;
  // Squeezed out, not cut: the reference stays, so the column's sinkage keeps counting the soil
  // that left sideways and the yield pressure keeps rising with it. Removed the ordinary way, the
  // reference would follow the surface down, the sinkage would stop at what compaction can take
  // (0.29 m on 2 m of soil) and a load above the yield pressure there would sink without end.
  const double taken = grid.squeezeOut(i, j, excess);
  int si = 0, sj = 0;
  if (grid.cellAt(side.x(), side.y(), si, sj))
    grid.addMass(si, sj, taken, material_.looseDensity);
  else
    ledger.leftDomain += taken;
}

void TrackSoilContact::transportShear(const std::vector<Eigen::Vector2d>& slipVelocity,
                                      const std::vector<char>& rowInContact, double beltSpeed, double h) {
  // dj/dt + v_b dj/dx = v_slip, x measured from the leading end, solved with implicit upwind
  // differences (stable for any Courant number). The leading row's centre lies half a pitch from
  // the inflow, where fresh soil enters with j = 0; this makes the steady state exact at the row
  // centres: j_r = v_slip / v_b * (r + 1/2) * pitch, i.e. Wong's j = i x. The change of j at a
  // row over the substep, divided by h, is the shear's rate in the track frame (zero in steady
  // state), which the radiation dashpot acts on.
  const int n = rows_;
  const bool forward = beltSpeed >= 0.0;
  const double speed = std::fabs(beltSpeed);
  Eigen::Vector2d upstream = Eigen::Vector2d::Zero();
  for (int step = 0; step < n; ++step) {
    const int r = forward ? step : n - 1 - step;
    const double distance = step == 0 ? 0.5 * rowPitch_ : rowPitch_;
    const double courant = speed * h / distance;
    const Eigen::Vector2d carried = (shear_[r] + courant * upstream) / (1.0 + courant);
    Eigen::Vector2d j = shearIncrement(carried, h * slipVelocity[r] / (1.0 + courant));
    if (!rowInContact[r]) j.setZero();  // a belt element off the ground carries no shear
    shearRate_[r] = rowInContact[r] ? Eigen::Vector2d((j - shear_[r]) / h) : Eigen::Vector2d::Zero();
    shear_[r] = j;
    upstream = j;
  }
}

Eigen::Vector2d TrackSoilContact::shearIncrement(const Eigen::Vector2d& j, const Eigen::Vector2d& dj) const {
  // Janosi-Hanamoto is a loading curve: the stress follows it while the displacement grows.
  // Soil sheared and then unloaded answers elastically, at the curve's initial stiffness
  // (c + p tan phi) / K, as Wong's repetitive shear tests show (Wong, Terramechanics and Off-Road
  // Vehicle Engineering, 2nd ed. 2010, on repetitive shear loading: the shear stress drops steeply on unloading and
  // the plastic displacement stays); j then goes back only as far as that stress drop asks. Taken
  // as an elastic displacement instead, a belt stopped after a metre of slip kept the full
  // strength on it until the ground had moved a metre back: the parked machine crept, and the
  // stored shear, larger than the driveline's force, spun a released belt up to 3.45 m/s.
  if (!(j.dot(dj) < 0.0)) return j + dj;
  const double k = bekker_.shearModulusK;
  const double norm = j.norm();
  const Eigen::Vector2d mobilised = (1.0 - std::exp(-norm / k)) / norm * j + dj / k;
  const double m = std::min(mobilised.norm(), 1.0 - 1e-12);
  if (!(m > 0.0)) return Eigen::Vector2d::Zero();
  return (-k * std::log1p(-m) / m) * mobilised;
}

double TrackSoilContact::wallWork(double top, double bottom) const {
  // Bekker's pressure integrated over the sinkage: int_top^bottom (kc / b + kphi) s^n ds.
  const double n1 = bekker_.n + 1.0;
  const double a = std::max(top, 0.0), b = std::max(bottom, 0.0);
  if (!(b > a)) return 0.0;
  return bekkerK_ * (std::pow(b, n1) - std::pow(a, n1)) / n1;
}

// One substep of the contact, stage by stage: the frame, the cells under the patches, the rut
// fill, the normal pass (pressure, plastic flow), the shear transport, the shear forces and the
// compaction resistance. Each stage is one function below; the order of the sums is fixed.
TrackContactResult TrackSoilContact::step(const TrackState& track, double h, HeightGrid& grid,
                                          MassLedger& ledger) {
  TrackContactResult out;
  const Frame f = frameOf(track, h);
  locatePatches(track, grid);
  pressPatches(track, f, grid, ledger, out);
  transportShear(slipVelocity_, rowInContact_, track.beltSpeed, h);
  const Eigen::Vector3d localShear = applyShear(track, f, out);
  applyCompactionResistance(track, f, h, grid, out);

  out.meanSinkage = patchesInContact_ > 0 ? sinkageSum_ / patchesInContact_ : 0.0;
  out.shearForce = localShear.x();
  const double groundSpeed = (f.rot.transpose() * track.linearVelocity).x();
  out.slip = trackSlip(track.beltSpeed, groundSpeed);
  return out;
}

TrackSoilContact::Frame TrackSoilContact::frameOf(const TrackState& track, double h) const {
  Frame f;
  f.rot = track.pose.linear();
  f.origin = track.pose.translation();
  f.plateNormal = f.rot.col(2);
  // Sinkage and penetration are measured along the plate's normal, as Bekker's plate test
  // measures them; the grid stores vertical columns, so a vertical depth d is a normal depth
  // d cos(tilt). A plate steeper than kMaxTilt is not a track on the ground.
  f.cosTilt = std::max(f.plateNormal.z(), std::cos(degToRad(kMaxTiltDeg)));
  f.ke = bekker_.elasticStiffness;
  f.patchArea = rowPitch_ * colPitch_;
  // Implicit damper: the force -C v_{n+1} with v_{n+1} = v_n / (1 + h C / m) for the supported
  // mass m and the whole track's damping C = c A (an upper bound on the contact's share), i.e.
  // backward Euler on the dashpot. Unconditionally stable, close to critical at small h.
  const double dampFactor = 1.0 / (1.0 + h * damping_ * length_ * width_ / supportedMass_);
  f.dampCoeff = damping_ * dampFactor;
  return f;
}

double TrackSoilContact::plateHeightAt(const Frame& f, const Eigen::Vector3d& q,
                                       const Eigen::Vector2d& c) const {
  // Plate height at a cell's centre (x, y): the plate is compared with the column at the
  // column's own centre. Comparing the plate at the patch's sample point instead would, on a
  // slope, misplace it by up to dx/2 tan(slope) (13 mm at 15 deg), eighty times the elastic
  // deflection, and lift most patches off the ground.
  // The plane is carried from the patch's own sample point q to the cell centre, its slope
  // bounded at kMaxTilt: a plate near vertical (or upside down) has no height at c worth the name,
  // and the plane's 1 / n_z would put it metres below the bedrock beside the patch (-36 m measured
  // at n_z = 0.001 on the bank, a bedrock penalty of 3.6e9 Pa).
  return q.z() - (f.plateNormal.x() * (c.x() - q.x()) + f.plateNormal.y() * (c.y() - q.y())) / f.cosTilt;
}

Eigen::Vector3d TrackSoilContact::patchPoint(const TrackState& track, int r, int c) const {
  return track.pose *
         Eigen::Vector3d(0.5 * length_ - (r + 0.5) * rowPitch_, -0.5 * width_ + (c + 0.5) * colPitch_, 0.0);
}

void TrackSoilContact::locatePatches(const TrackState& track, const HeightGrid& grid) {
  // The cell beneath each patch (-1: off the grid), and the sorted set of them.
  patchCell_.assign(static_cast<std::size_t>(rows_) * cols_, -1);
  for (int r = 0; r < rows_; ++r)
    for (int c = 0; c < cols_; ++c) {
      const Eigen::Vector3d p = patchPoint(track, r, c);
      int i = 0, j = 0;
      if (grid.cellAt(p.x(), p.y(), i, j))
        patchCell_[static_cast<std::size_t>(r) * cols_ + c] = grid.index(i, j);
    }
  cells_.clear();
  for (int k : patchCell_)
    if (k >= 0) cells_.push_back(k);
  std::sort(cells_.begin(), cells_.end());
  cells_.erase(std::unique(cells_.begin(), cells_.end()), cells_.end());
}

Eigen::Vector3d TrackSoilContact::sidePointOf(const TrackState& track, const HeightGrid& grid, double xr,
                                              double yc, const Eigen::Vector3d& p) const {
  // First cell beside the track that no patch of it presses, on the patch's side: where soil
  // squeezed out of this column goes. (Testing for a cell centre outside the contact rectangle
  // picks the patch's own cell where an edge patch's cell centre lies beyond the track's side, up
  // to dx/2 out: soil put back there raises the reference with it, and squeezed out again without
  // moving it, it ratchets the sinkage and the yield pressure up every substep, to 5 MPa on the
  // bank.)
  const double side = 0.5 * width_;
  const double sign = yc >= 0.0 ? 1.0 : -1.0;
  Eigen::Vector3d sidePoint = p;
  for (double offset = 0.5 * cellSize_;; offset += 0.5 * cellSize_) {
    sidePoint = track.pose * Eigen::Vector3d(xr, sign * (side + offset), 0.0);
    int si = 0, sj = 0;
    if (!grid.cellAt(sidePoint.x(), sidePoint.y(), si, sj)) break;
    if (!std::binary_search(cells_.begin(), cells_.end(), grid.index(si, sj))) break;
  }
  return sidePoint;
}

void TrackSoilContact::pressPatches(const TrackState& track, const Frame& f, HeightGrid& grid,
                                    MassLedger& ledger, TrackContactResult& out) {
  slipVelocity_.assign(rows_, Eigen::Vector2d::Zero());
  rowInContact_.assign(rows_, 0);
  patchPressure_.assign(static_cast<std::size_t>(rows_) * cols_, -1.0);
  patchSinkage_.assign(patchPressure_.size(), 0.0);
  sinkageSum_ = 0.0;
  patchesInContact_ = 0;
  for (int r = 0; r < rows_; ++r) {
    const double xr = 0.5 * length_ - (r + 0.5) * rowPitch_;
    for (int c = 0; c < cols_; ++c) pressPatch(track, f, r, c, grid, ledger, out);
    // Slip velocity of the belt against the ground at this row, track frame.
    const Eigen::Vector3d rowPoint = track.pose * Eigen::Vector3d(xr, 0.0, 0.0);
    const Eigen::Vector3d vRow =
        f.rot.transpose() * (track.linearVelocity + track.angularVelocity.cross(rowPoint - f.origin));
    if (rowInContact_[r]) slipVelocity_[r] = Eigen::Vector2d(vRow.x() - track.beltSpeed, vRow.y());
  }
}

void TrackSoilContact::pressPatch(const TrackState& track, const Frame& f, int r, int c, HeightGrid& grid,
                                  MassLedger& ledger, TrackContactResult& out) {
  const double xr = 0.5 * length_ - (r + 0.5) * rowPitch_;
  const double yc = -0.5 * width_ + (c + 0.5) * colPitch_;
  const Eigen::Vector3d p = track.pose * Eigen::Vector3d(xr, yc, 0.0);
  int i = 0, j = 0;
  if (!grid.cellAt(p.x(), p.y(), i, j)) return;
  const double plate = plateHeightAt(f, p, grid.cellCenter(i, j));
  const double bed = grid.bedrock(i, j);
  const double floor = std::max(plate, bed);  // the soil cannot be pressed below bedrock
  double penetration = (grid.height(i, j) - floor) * f.cosTilt;
  const bool onBedrock = plate < bed;
  if (!(penetration > 0.0) && !onBedrock) return;
  sinkageSum_ += (grid.bekkerReference(i, j) - plate) * f.cosTilt;
  ++patchesInContact_;

  double soilPressure = 0.0;
  double yield = 0.0;  // Pa, Bekker's pressure at this sinkage: the soil carries no more
  bool flowing = false;
  if (penetration > 0.0 && onBedrock) {
    // The plate has reached the rock: the penalty's deflection stands for a rigid floor, not
    // a gap, so the soil left between plate and rock has no thickness to stay in and is
    // squeezed out sideways, all of it. Kept as a film, it would carry Bekker's pressure at
    // the full sinkage of the layer (for 5 cm of sand under 40 t, a fifth of the load) on a
    // thickness of yield / k_e, a tenth of a millimetre: Bekker's law is a law of deep soil
    // and holds for no layer thinner than its sinkage.
    lowerSurface(i, j, penetration / f.cosTilt, sidePointOf(track, grid, xr, yc, p), grid, ledger);
    penetration = 0.0;
  }
  if (penetration > 0.0) {
    const double sinkage = (grid.bekkerReference(i, j) - floor) * f.cosTilt;
    yield = bekkerK_ * std::pow(std::max(sinkage, 0.0), bekker_.n);
    if (f.ke * penetration > yield) {
      flowing = true;
      // Plastic flow: the surface drops until the elastic part carries the yield pressure.
      lowerSurface(i, j, (penetration - yield / f.ke) / f.cosTilt, sidePointOf(track, grid, xr, yc, p), grid,
                   ledger);
      penetration = std::max(0.0, grid.height(i, j) - floor) * f.cosTilt;
    }
    soilPressure = f.ke * penetration;
  }
  // Bedrock: a rigid floor, as stiff as the soil's elastic contact so that the stable
  // substep stays the same; it pushes along its own normal.
  double rockPressure = onBedrock ? f.ke * (bed - plate) * f.cosTilt : 0.0;
  const Eigen::Vector3d vPoint = track.linearVelocity + track.angularVelocity.cross(p - f.origin);
  const double dashpot = -f.dampCoeff * f.plateNormal.dot(vPoint);
  if (onBedrock)
    rockPressure = std::max(0.0, rockPressure + dashpot);
  else
    soilPressure = dampedSoilPressure(soilPressure, dashpot, yield, flowing);
  const double pressure = soilPressure + rockPressure;
  const std::size_t q = static_cast<std::size_t>(r) * cols_ + c;
  rowInContact_[r] = 1;
  patchPressure_[q] = pressure;
  patchSinkage_[q] = (grid.bekkerReference(i, j) - grid.height(i, j)) * f.cosTilt;

  Eigen::Vector3d force = soilPressure * f.patchArea * terrainNormal(grid, i, j);
  if (onBedrock) force += rockPressure * f.patchArea * bedrockNormal(grid, i, j);
  out.normalLoad += pressure * f.patchArea;
  out.force += force;
  out.torque += (p - f.origin).cross(force);
}

double TrackSoilContact::dampedSoilPressure(double soilPressure, double dashpot, double yield, bool flowing) {
  // The dashpot acts on the rate at which the plate closes on the ground, its velocity along
  // its own normal: sliding along its plane compresses nothing (fresh soil ahead is taken
  // by the plastic branch), whereas the terrain normal, tilted on a slope or at a rut's edge,
  // would turn the forward speed into a spurious damping pressure. It damps the floor where
  // the track is on bedrock, else the soil. Where the soil flows this substep the pressure is
  // Bekker's, rate-independent: the dashpot does not add to it. A plate trimmed by a small
  // angle a and sliding at v closes on the soil at a v all along its length; the critical
  // dashpot on that rate (3.3e6 Pa s/m x 0.03 m/s at a = 0.01 rad, 2.9 m/s) would carry the
  // vehicle on a viscous pressure larger than the yield pressure and lift it out of its rut.
  if (flowing) return std::clamp(soilPressure + dashpot, 0.0, yield);
  // Below the yield the dashpot damps the elastic contact, but its part of the pressure is
  // bounded by the yield pressure: the damper stands for the soil's rate effects (the
  // radiation of the elastic contact), and a soil at most doubles its strength by them.
  // Unbounded, a track slamming back down (the dozer sliding back off a 30 degree bank,
  // closing at 0.5 m/s) met 1.5-2 MPa of dashpot on soil yielding at 0.3-0.6 MPa, which
  // threw its end up and pitched the dozer past 80 degrees. The implicit damper already
  // keeps the dashpot below what stops the supported mass's normal motion in one substep,
  // m |v_n| / (A h) per unit area, and a soil contact only pushes.
  return std::max(0.0, soilPressure + std::min(dashpot, yield));
}

Eigen::Vector3d TrackSoilContact::applyShear(const TrackState& track, const Frame& f,
                                             TrackContactResult& out) const {
  // Shear, Janosi-Hanamoto on this substep's displacement, plus the radiation dashpot on its
  // rate, the sum bounded by the Mohr-Coulomb strength c + p tan(phi).
  Eigen::Vector3d localShear = Eigen::Vector3d::Zero();
  for (int r = 0; r < rows_; ++r) {
    if (!rowInContact_[r]) continue;
    const double xr = 0.5 * length_ - (r + 0.5) * rowPitch_;
    const Eigen::Vector2d& jr = shear_[r];
    const double jNorm = jr.norm();
    const double mobilised = 1.0 - std::exp(-jNorm / bekker_.shearModulusK);
    const Eigen::Vector2d direction = jNorm > 0.0 ? Eigen::Vector2d(jr / jNorm) : Eigen::Vector2d::Zero();
    for (int c = 0; c < cols_; ++c) {
      const double pressure = patchPressure_[static_cast<std::size_t>(r) * cols_ + c];
      if (pressure < 0.0) continue;
      const double strength = bekker_.cohesion + pressure * tanPhi_;
      Eigen::Vector2d tau = -strength * mobilised * direction - shearDamping_ * shearRate_[r];
      const double magnitude = tau.norm();
      if (magnitude > strength) tau *= strength / magnitude;
      const Eigen::Vector3d shearLocal(tau.x() * f.patchArea, tau.y() * f.patchArea, 0.0);
      const double yc = -0.5 * width_ + (c + 0.5) * colPitch_;
      const Eigen::Vector3d p = track.pose * Eigen::Vector3d(xr, yc, 0.0);
      const Eigen::Vector3d force = f.rot * shearLocal;
      localShear += shearLocal;
      out.shearWorld += force;
      out.force += force;
      out.torque += (p - f.origin).cross(force);
    }
  }
  return localShear;
}

void TrackSoilContact::applyCompactionResistance(const TrackState& track, const Frame& f, double h,
                                                 const HeightGrid& grid, TrackContactResult& out) const {
  // Compaction resistance (Bekker), charged as the plastic work of making the rut per metre
  // travelled, which is how Bekker derives R_c. A strip of soil of width b passing under the
  // track is pressed, row after row, from the sinkage it arrived with to the deepest the plate
  // presses it; at each depth the soil yields at Bekker's pressure, so the work per metre of
  // travel is b int p ds over that range, and summed over the rows of a column it telescopes to
  // b (kc / b + kphi) (z^(n+1) - z0^(n+1)) / (n+1): R_c for a rut of depth z cut into soil already
  // pressed to z0 (0 for fresh soil, the old rut for a second pass). Each row's share, the work
  // between the deepest sinkage ahead of it and its own, is the horizontal component of the
  // pressure on the inclined run of a real track (a flat plate makes its whole rut at the
  // leading row), applied where that row presses. The strip starts at the cell just ahead of the
  // leading row; where the trim lifts a row above the soil behind it, nothing is pressed there.
  // The rut's leading wall is a vertical face of soil: it resists the travel over the ground,
  // horizontally, along the track's heading. Taken along the tilted track axis instead, on a
  // track pitched up a bank and sliding back, it pushes the track down into the ground.
  const Eigen::Vector3d heading(f.rot(0, 0), f.rot(1, 0), 0.0);
  const double headingNorm = heading.norm();
  const double vGround = headingNorm > 1e-6 ? track.linearVelocity.dot(heading) / headingNorm : 0.0;
  const double travel = vGround >= 0.0 ? 1.0 : -1.0;
  const double engaged = std::min(1.0, std::fabs(vGround) / kWallSpeedEps);
  if (!(engaged > 0.0)) return;
  const Eigen::Vector3d against = -travel * heading / headingNorm;
  Eigen::Vector3d resistForce = Eigen::Vector3d::Zero(), resistTorque = Eigen::Vector3d::Zero();
  double resistTotal = 0.0;
  for (int c = 0; c < cols_; ++c) {
    const double yc = -0.5 * width_ + (c + 0.5) * colPitch_;
    const Eigen::Vector3d ahead = track.pose * Eigen::Vector3d(travel * 0.5 * (length_ + rowPitch_), yc, 0.0);
    int i = 0, j = 0;
    double deepest = 0.0;  // m, deepest sinkage this strip has been pressed to so far
    if (grid.cellAt(ahead.x(), ahead.y(), i, j))
      deepest = std::max(0.0, (grid.bekkerReference(i, j) - grid.height(i, j)) * f.cosTilt);
    for (int step = 0; step < rows_; ++step) {
      const int r = travel > 0.0 ? step : rows_ - 1 - step;
      const double sinkage = patchSinkage_[static_cast<std::size_t>(r) * cols_ + c];
      if (!(sinkage > deepest)) continue;
      const double resistance = engaged * colPitch_ * wallWork(deepest, sinkage);
      deepest = sinkage;
      const double xr = 0.5 * length_ - (r + 0.5) * rowPitch_;
      const Eigen::Vector3d q = track.pose * Eigen::Vector3d(xr, yc, 0.0);
      const Eigen::Vector3d force = resistance * against;
      resistTotal += resistance;
      resistForce += force;
      resistTorque += (q - f.origin).cross(force);
    }
  }
  // The resistance opposes the travel and must not reverse it: applied explicitly, a force
  // larger than the one that stops the supported mass within the substep, m |v| / h, would
  // drive the track backwards and the next substep forwards again (a deep rut or a steep bank
  // asks for more than that at low speed). Capped there, it is backward Euler on a rigid stop.
  const double scale = std::min(1.0, supportedMass_ * std::fabs(vGround) / (h * resistTotal));
  out.motionResistance = scale * resistTotal;
  out.resistanceWorld = scale * resistForce;
  out.force += scale * resistForce;
  out.torque += scale * resistTorque;
}

void TrackSoilContact::save(StateWriter& out) const {
  out.tag("TRAK");
  out.put(shear_);
  out.put(shearRate_);
}

void TrackSoilContact::restore(StateReader& in) {
  in.expectTag("TRAK");
  in.getSized(shear_, static_cast<std::size_t>(rows_), "track shear rows");
  in.getSized(shearRate_, static_cast<std::size_t>(rows_), "track shear-rate rows");
}

}  // namespace soil
