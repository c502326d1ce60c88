#include "src/render/Machine.h"

#include <algorithm>
#include <cmath>

namespace soilbox {
namespace {

using Part = vehicle::BodyBox::Part;
using Shape = RenderBox::Shape;

const Eigen::Vector3f kGlass(0.20f, 0.27f, 0.33f);
const Eigen::Vector3f kDark(0.09f, 0.09f, 0.10f);

// A piece in the frame `body`: centre c and half extents h in m of that frame, turned by
// `pitch` rad about the frame's y axis.
void put(std::vector<RenderBox>& out, const Eigen::Isometry3d& body, const Eigen::Vector3d& c,
         const Eigen::Vector3d& h, const Eigen::Vector3f& color, Shape shape = Shape::Box,
         double pitch = 0.0) {
  Eigen::Isometry3d local = Eigen::Isometry3d::Identity();
  local.translation() = c;
  if (pitch != 0.0) local.linear() = Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()).toRotationMatrix();
  out.push_back({body * local, h, color, shape, 1.0f});
}

// A box between fractions [a, b] of the half extents e (per axis, -1..1).
void span(std::vector<RenderBox>& out, const Eigen::Isometry3d& body, const Eigen::Vector3d& e,
          const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3f& color) {
  const Eigen::Vector3d lo = a.cwiseProduct(e), hi = b.cwiseProduct(e);
  put(out, body, 0.5 * (lo + hi), 0.5 * (hi - lo).cwiseAbs(), color);
}

// Engine body, hood, grille, cab with its posts, glass and roof, exhaust stack.
void chassis(std::vector<RenderBox>& out, const Eigen::Isometry3d& pose, const Eigen::Vector3d& e) {
  span(out, pose, e, {-1.0, -1.0, -1.0}, {0.40, 1.0, 0.05}, kMachineYellow);      // rear body
  span(out, pose, e, {0.40, -0.78, -1.0}, {1.0, 0.78, 0.30}, kMachineYellow);     // engine hood
  span(out, pose, e, {0.985, -0.62, -0.70}, {1.015, 0.62, 0.22}, kDark);          // grille
  span(out, pose, e, {-1.02, -0.80, -0.9}, {-0.96, 0.80, -0.15}, kMachineSteel);  // counterweight
  const double cabTop = 0.05 + 1.25 / std::max(e.z(), 1e-6);                      // cab about 1.25 m tall
  const double x0 = -0.92, x1 = 0.12, y = 0.78;
  span(out, pose, e, {x0 + 0.03, -y + 0.03, 0.05}, {x1 - 0.03, y - 0.03, cabTop - 0.05}, kGlass);
  for (double px : {x0, x1 - 0.07})
    for (double py : {-y, y - 0.07})
      span(out, pose, e, {px, py, 0.05}, {px + 0.07, py + 0.07, cabTop}, kMachineYellow);  // posts
  span(out, pose, e, {x0 - 0.04, -y - 0.04, cabTop - 0.02}, {x1 + 0.04, y + 0.04, cabTop + 0.06},
       kMachineYellow);  // roof
  const double stackTop = 0.30 + 0.9 / std::max(e.z(), 1e-6);
  put(out, pose, {0.78 * e.x(), 0.45 * e.y(), 0.5 * (0.30 + stackTop) * e.z()},
      {0.07, 0.5 * (stackTop - 0.30) * e.z(), 0.07}, kDark, Shape::Cylinder, 0.0);
  // The stack's axis must stand up: a cylinder's axis is its frame's y, turn it to z.
  Eigen::Isometry3d up = Eigen::Isometry3d::Identity();
  up.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  out.back().pose = out.back().pose * up;
}

// Track frame, sprocket (rear), idler (front), rollers, and a belt of shoes with grousers
// around the track's stadium outline (straight runs top and bottom, half circles at the ends).
void track(std::vector<RenderBox>& out, const Eigen::Isometry3d& pose, const Eigen::Vector3d& e) {
  const double r = e.z();                            // m, end radius: half the track height
  const double straight = std::max(0.0, e.x() - r);  // m, half length of the straight runs
  const double wheelR = std::max(0.05, r - 0.09);
  span(out, pose, e, {-straight / e.x(), -0.55, -0.55}, {straight / e.x(), 0.55, 0.45}, kMachineYellow);
  put(out, pose, {-straight, 0, 0}, {wheelR, 0.75 * e.y(), wheelR}, kMachineSteel, Shape::Cylinder);
  put(out, pose, {straight, 0, 0}, {0.92 * wheelR, 0.75 * e.y(), 0.92 * wheelR}, kMachineSteel,
      Shape::Cylinder);
  const int rollers = std::max(2, static_cast<int>(2.0 * straight / 0.45));
  for (int k = 0; k < rollers; ++k) {
    const double x = -straight + 2.0 * straight * (k + 0.5) / rollers;
    put(out, pose, {x, 0, -r + 0.09 + 0.12}, {0.12, 0.6 * e.y(), 0.12}, kMachineSteel, Shape::Cylinder);
  }
  // Shoes every ~0.2 m of the belt's length, each a plate with a grouser standing outwards.
  const double perimeter = 4.0 * straight + 2.0 * M_PI * r;
  const int shoes = std::max(8, static_cast<int>(std::lround(perimeter / 0.2)));
  const double pitch = perimeter / shoes;
  for (int k = 0; k < shoes; ++k) {
    double s = (k + 0.5) * pitch;  // arc length from the front end of the bottom run, going back
    Eigen::Vector3d p, outward;
    double angle;              // rad, the shoe's pitch about y
    if (s < 2.0 * straight) {  // bottom run, front to back
      p = {straight - s, 0, -r};
      outward = {0, 0, -1};
      angle = 0.0;
    } else if ((s -= 2.0 * straight) < M_PI * r) {  // rear half circle, bottom to top
      const double a = s / r;
      p = {-straight - r * std::sin(a), 0, -r * std::cos(a)};
      outward = {-std::sin(a), 0, -std::cos(a)};
      angle = -a;
    } else if ((s -= M_PI * r) < 2.0 * straight) {  // top run, back to front
      p = {-straight + s, 0, r};
      outward = {0, 0, 1};
      angle = M_PI;
    } else {  // front half circle, top to bottom
      const double a = (s - 2.0 * straight) / r;
      p = {straight + r * std::sin(a), 0, r * std::cos(a)};
      outward = {std::sin(a), 0, std::cos(a)};
      angle = M_PI - a;
    }
    put(out, pose, p - 0.03 * outward, {0.46 * pitch, e.y(), 0.03}, kMachineRubber, Shape::Box, angle);
    put(out, pose, p + 0.025 * outward, {0.025, e.y(), 0.025}, kDark, Shape::Box, angle);
  }
}

// The moldboard: kSlats slats along an arc concave to +x, end plates, a cutting edge, and two
// ribs on the back where the push arms meet it.
void blade(std::vector<RenderBox>& out, const Eigen::Isometry3d& pose, const Eigen::Vector3d& e) {
  constexpr int kSlats = 9;
  const double spread = 0.75;  // rad, half the arc's angle
  const double radius = e.z() / std::sin(spread);
  const double cx = -e.x() + radius;  // the arc's deepest point touches the box's back face
  const double seg = radius * 2.0 * spread / kSlats;
  for (int k = 0; k < kSlats; ++k) {
    const double a = -spread + (k + 0.5) * 2.0 * spread / kSlats;  // 0 at mid height
    const Eigen::Vector3d p(cx - radius * std::cos(a), 0.0, radius * std::sin(a));
    // The slat's plate lies tangent to the arc: its normal points to the centre (+x at a = 0).
    put(out, pose, p, {0.04, e.y(), 0.55 * seg}, k == 0 ? kMachineSteel : kMachineYellow, Shape::Box, a);
  }
  const double front = cx - radius * std::cos(spread);
  for (double y : {-e.y(), e.y()})  // end plates, from the arc's back to its tips
    put(out, pose, {0.5 * (front - e.x()), y, 0.0}, {0.5 * (front + e.x()) + 0.04, 0.03, e.z()},
        kMachineYellow);
  put(out, pose, {front + 0.02, 0, -e.z() + 0.04}, {0.05, 1.01 * e.y(), 0.05}, kMachineSteel);  // edge
  for (double y : {-0.55 * e.y(), 0.55 * e.y()})
    put(out, pose, {-e.x() - 0.05, y, 0.0}, {0.06, 0.06, 0.8 * e.z()}, kMachineYellow);
}

}  // namespace

void appendMachine(const std::vector<vehicle::BodyBox>& parts, std::vector<RenderBox>& out) {
  for (const vehicle::BodyBox& b : parts) {
    const Eigen::Vector3d e = b.halfExtents.cwiseAbs();
    switch (b.part) {
      case Part::Chassis:
        chassis(out, b.pose, e);
        break;
      case Part::Track:
        track(out, b.pose, e);
        break;
      case Part::Blade:
        blade(out, b.pose, e);
        break;
      case Part::Arm:
        out.push_back({b.pose, e, kMachineYellow, Shape::Box, 1.0f});
        break;
    }
  }
}

}  // namespace soilbox
