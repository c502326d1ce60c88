#include "src/render/Camera.h"

#include <cmath>
#include <stdexcept>

namespace soilbox {

CameraView fixedView(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, double fovDeg) {
  CameraView view;
  view.eye = eye;
  view.target = target;
  view.fovDeg = fovDeg;
  return view;
}

FollowCamera::FollowCamera(double distance, double height, double fovDeg)
    : distance_(distance), height_(height), fovDeg_(fovDeg) {
  if (!(distance > 0.0) || !std::isfinite(distance))
    throw std::invalid_argument("FollowCamera: distance must be a finite value > 0 m");
  if (!(height >= 0.0) || !std::isfinite(height))
    throw std::invalid_argument("FollowCamera: height must be a finite value >= 0 m");
  if (!(fovDeg > 0.0 && fovDeg < 180.0))
    throw std::invalid_argument("FollowCamera: fovDeg must lie in (0, 180) deg");
}

CameraView FollowCamera::update(const Eigen::Vector3d& targetPos, double headingRad, double dt) {
  if (!targetPos.allFinite() || !std::isfinite(headingRad) || !(dt >= 0.0) || !std::isfinite(dt))
    throw std::invalid_argument("FollowCamera::update: needs a finite target, heading and dt >= 0");
  if (!started_) {
    target_ = targetPos;
    heading_ = headingRad;
    started_ = true;
  } else {
    const double aPos = 1.0 - std::exp(-dt / kPositionTau);
    const double aHead = 1.0 - std::exp(-dt / kHeadingTau);
    target_ += aPos * (targetPos - target_);
    // Filter along the shortest turn so that a heading that wraps at +-pi does not spin the
    // camera the long way round.
    const double turn = std::remainder(headingRad - heading_, 2.0 * M_PI);
    heading_ += aHead * turn;
  }
  const double azimuth = heading_ + M_PI + kSideAngle;
  CameraView view;
  view.target = target_;
  view.eye = target_ + Eigen::Vector3d(distance_ * std::cos(azimuth),
                                       distance_ * std::sin(azimuth), height_);
  view.fovDeg = fovDeg_;
  return view;
}

}  // namespace soilbox
