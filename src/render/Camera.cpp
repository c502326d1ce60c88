#include "src/render/Camera.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include <Eigen/Geometry>

namespace soilbox {

Eigen::Matrix4d viewMatrix(const CameraView& v) {
  const Eigen::Vector3d f = (v.target - v.eye).normalized();
  Eigen::Vector3d up = v.up.normalized();
  if (std::abs(f.dot(up)) > 0.999999)
    up = std::abs(f.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d s = f.cross(up).normalized();
  const Eigen::Vector3d u = s.cross(f);
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.block<1, 3>(0, 0) = s.transpose();
  m.block<1, 3>(1, 0) = u.transpose();
  m.block<1, 3>(2, 0) = -f.transpose();
  m(0, 3) = -s.dot(v.eye);
  m(1, 3) = -u.dot(v.eye);
  m(2, 3) = f.dot(v.eye);
  return m;
}

Eigen::Matrix4d projectionMatrix(const CameraView& v, double aspect, double zNear, double zFar) {
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();
  if (v.orthographic) {
    const double h = v.orthoHalfHeight, w = h * aspect;
    p(0, 0) = 1.0 / w;
    p(1, 1) = 1.0 / h;
    p(2, 2) = -2.0 / (zFar - zNear);
    p(2, 3) = -(zFar + zNear) / (zFar - zNear);
    p(3, 3) = 1.0;
    return p;
  }
  const double f = 1.0 / std::tan(v.fovDeg * M_PI / 360.0);
  p(0, 0) = f / aspect;
  p(1, 1) = f;
  p(2, 2) = (zFar + zNear) / (zNear - zFar);
  p(2, 3) = 2.0 * zFar * zNear / (zNear - zFar);
  p(3, 2) = -1.0;
  return p;
}

Eigen::Vector3d projectToImage(const CameraView& view, int width, int height, const Eigen::Vector3d& world) {
  const Eigen::Vector4d eye = viewMatrix(view) * world.homogeneous();
  // Image x and y do not depend on the depth range; any valid one will do.
  const Eigen::Vector4d clip = projectionMatrix(view, static_cast<double>(width) / height, 0.1, 1000.0) * eye;
  const double w = view.orthographic ? 1.0 : clip.w();
  return {0.5 * (clip.x() / w + 1.0) * width, 0.5 * (1.0 - clip.y() / w) * height, -eye.z()};
}

bool cameraPresetNamed(const std::string& name, CameraPreset& out) {
  static const std::pair<const char*, CameraPreset> kNames[] = {{"follow", CameraPreset::Follow},
                                                                {"side", CameraPreset::Side},
                                                                {"blade", CameraPreset::Blade},
                                                                {"top", CameraPreset::Top},
                                                                {"fixed", CameraPreset::Fixed}};
  for (const auto& [n, p] : kNames)
    if (name == n) {
      out = p;
      return true;
    }
  return false;
}

CameraRig::CameraRig(CameraPreset preset, double followDistance, double followHeight, double fovDeg)
    : preset_(preset), distance_(followDistance), height_(followHeight), fovDeg_(fovDeg) {
  if (preset == CameraPreset::Fixed) throw std::invalid_argument("CameraRig: the fixed camera does not move");
  if (!(followDistance > 0.0) || !std::isfinite(followDistance) || !(followHeight >= 0.0) ||
      !std::isfinite(followHeight) || !(fovDeg > 0.0 && fovDeg < 180.0))
    throw std::invalid_argument("CameraRig: needs distance > 0 m, height >= 0 m and 0 < fovDeg < 180");
}

CameraView CameraRig::update(const RigTarget& t, double dt) {
  if (!t.bladeCenter.allFinite() || !t.bladeEdge.allFinite() || !std::isfinite(t.heading) || !(dt >= 0.0) ||
      !std::isfinite(dt))
    throw std::invalid_argument("CameraRig::update: needs a finite target, heading and dt >= 0");
  const Eigen::Vector3d ahead(std::cos(t.heading), std::sin(t.heading), 0.0);
  Eigen::Vector3d look;
  switch (preset_) {
    case CameraPreset::Follow:
      look = 0.5 * (t.bladeCenter + t.bladeEdge) + kBermLead * ahead;
      break;
    case CameraPreset::Side:
      look = t.bladeCenter - 1.0 * ahead;
      break;
    case CameraPreset::Blade:
      look = t.bladeEdge + 0.4 * (t.bladeCenter - t.bladeEdge);
      break;
    default:
      look = t.bladeCenter;
      break;
  }
  if (!started_) {
    target_ = look;
    heading_ = t.heading;
    started_ = true;
  } else {
    target_ += (1.0 - std::exp(-dt / kPositionTau)) * (look - target_);
    heading_ += (1.0 - std::exp(-dt / kHeadingTau)) * std::remainder(t.heading - heading_, 2.0 * M_PI);
  }
  auto around = [&](double azimuth, double distance, double height) -> Eigen::Vector3d {
    const double a = heading_ + azimuth;
    return target_ + Eigen::Vector3d(distance * std::cos(a), distance * std::sin(a), height);
  };
  CameraView v;
  v.target = target_;
  v.fovDeg = fovDeg_;
  switch (preset_) {
    case CameraPreset::Follow:
      v.eye = around(kFollowAzimuth, distance_, height_);
      break;
    case CameraPreset::Side:
      v.eye = around(0.5 * M_PI, 11.0, 1.6);
      break;
    case CameraPreset::Blade:
      v.eye = around(0.6, 4.2, 1.4);
      v.fovDeg = std::min(fovDeg_, 45.0);
      break;
    default:
      v.eye = target_ + Eigen::Vector3d(0.0, 0.0, 60.0);
      v.up = Eigen::Vector3d::UnitY();
      v.orthographic = true;
      v.orthoHalfHeight = kTopHalfHeight;
      break;
  }
  return v;
}

}  // namespace soilbox
