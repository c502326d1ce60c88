#pragma once
// Cameras for the off-screen renderer: the view a frame is drawn from, a follow camera that
// trails the dozer, and a fixed camera.
//
// Design note. The follow camera sits behind the target's heading and a little to one side
// (so the blade and the berm it pushes stay in view), at a horizontal distance and a height
// above the target. Raw vehicle poses jitter from step to step (track contact, suspension), so
// the camera does not copy them: it low-passes the target position and the heading with
// first-order exponential filters, alpha = 1 - exp(-dt / tau), which are independent of the
// frame rate and bit-for-bit deterministic. The eye is then placed from the filtered values, so
// at rest it converges exactly to the configured offset.
#include <Eigen/Core>

namespace soilbox {

/// Where a frame is seen from: world coordinates, z up.
struct CameraView {
  Eigen::Vector3d eye;
  Eigen::Vector3d target;
  Eigen::Vector3d up{0, 0, 1};
  double fovDeg = 50;  ///< deg, vertical field of view
};

/// A camera that stays where the scene puts it.
CameraView fixedView(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, double fovDeg);

class FollowCamera {
 public:
  /// distance: m, horizontal distance from the target to the eye; height: m, eye height above
  /// the target; fovDeg: deg, vertical field of view. Throws std::invalid_argument unless
  /// distance > 0, height >= 0 and 0 < fovDeg < 180.
  FollowCamera(double distance, double height, double fovDeg);

  /// Advances the filters by dt (s, >= 0) towards the target at targetPos (m) heading
  /// headingRad (rad, about +z from +x) and returns the view. The first call snaps to the
  /// target without smoothing.
  CameraView update(const Eigen::Vector3d& targetPos, double headingRad, double dt);

  /// rad, how far the eye is turned from straight behind the heading (towards -y of the
  /// target's frame, i.e. behind and to the right of the driver).
  static constexpr double kSideAngle = 0.4363323129985824;  // 25 deg
  /// s, filter time constants: the look-at point follows in about 0.25 s, the heading in about
  /// 0.6 s (slow enough that a pivot turn swings the view smoothly). Chosen by eye for a
  /// dozer turning at up to ~30 deg/s; not taken from a source.
  static constexpr double kPositionTau = 0.25;
  static constexpr double kHeadingTau = 0.6;

 private:
  double distance_;
  double height_;
  double fovDeg_;
  bool started_ = false;
  Eigen::Vector3d target_ = Eigen::Vector3d::Zero();  // m, filtered look-at point
  double heading_ = 0.0;                              // rad, filtered heading (unwrapped)
};

}  // namespace soilbox
