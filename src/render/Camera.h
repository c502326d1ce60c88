#pragma once
// Cameras for the off-screen renderer: the view a frame is drawn from (perspective or
// orthographic) and the moving presets of --camera (CameraRig: follow, side, blade, top); the
// fixed camera is the scene's own position and target.
//
// Design note. The follow camera sits behind the target's heading and a little to one side
// (so the blade and the berm it pushes stay in view), at a horizontal distance and a height
// above the target. Raw vehicle poses jitter from step to step (track contact, suspension), so
// the camera does not copy them: it low-passes the target position and the heading with
// first-order exponential filters, alpha = 1 - exp(-dt / tau), which are independent of the
// frame rate and bit-for-bit deterministic. The eye is then placed from the filtered values, so
// at rest it converges exactly to the configured offset.
#include <Eigen/Core>
#include <string>

namespace soilbox {

/// Where a frame is seen from: world coordinates, z up.
struct CameraView {
  Eigen::Vector3d eye;
  Eigen::Vector3d target;
  Eigen::Vector3d up{0, 0, 1};
  double fovDeg = 50;  ///< deg, vertical field of view
  /// Orthographic instead of perspective: the frame spans 2 * orthoHalfHeight m vertically.
  bool orthographic = false;
  double orthoHalfHeight = 10.0;  ///< m
};

/// Column-major 4x4 matrices of a view (world to eye: the look-at) and of its projection
/// (perspective, or orthographic when view.orthographic), zNear < zFar in m.
Eigen::Matrix4d viewMatrix(const CameraView& view);
Eigen::Matrix4d projectionMatrix(const CameraView& view, double aspect, double zNear, double zFar);

/// Where a world point lands in a width x height frame: x and y in pixels from the top-left
/// corner (column, row), z the depth along the view (m, > 0 in front of the eye). Uses the
/// renderer's projection, so a test can say where an object is drawn.
Eigen::Vector3d projectToImage(const CameraView& view, int width, int height, const Eigen::Vector3d& world);

/// The camera presets of a run (docs/cli.md, --camera).
enum class CameraPreset { Follow, Side, Blade, Top, Fixed };
/// "follow", "side", "blade", "top", "fixed"; returns false for any other name.
bool cameraPresetNamed(const std::string& name, CameraPreset& out);

/// What a moving camera looks at, read from the vehicle at a frame's time.
struct RigTarget {
  Eigen::Vector3d bladeCenter = Eigen::Vector3d::Zero();  ///< m, centre of the moldboard box
  Eigen::Vector3d bladeEdge = Eigen::Vector3d::Zero();    ///< m, midpoint of the cutting edge
  double heading = 0.0;                                   ///< rad, about +z from +x
};

/// The moving presets (follow, side, blade, top): the look-at point and the heading are
/// low-passed with first-order filters (alpha = 1 - exp(-dt / tau)), then the eye is placed from
/// the filtered values.
///  - follow: ahead of the dozer and to its left (azimuth kFollowAzimuth from the heading),
///    looking at the ground just ahead of the blade, so the moldboard, the cut and the berm it
///    pushes are in view; distance and height from the scene's follow_distance/follow_height.
///  - side: square to the dozer's left, low, looking at the blade.
///  - blade: close to the cutting edge, ahead and to the left, looking at it.
///  - top: orthographic, straight down over the blade, world +y up the frame (a height map).
class CameraRig {
 public:
  /// preset != Fixed; followDistance > 0 m, followHeight >= 0 m, 0 < fovDeg < 180 (else
  /// std::invalid_argument).
  CameraRig(CameraPreset preset, double followDistance, double followHeight, double fovDeg);
  /// Advances the filters by dt (s, >= 0); the first call snaps to the target.
  CameraView update(const RigTarget& target, double dt);

  static constexpr double kFollowAzimuth = 0.9599310885968813;  ///< rad, 55 deg left of ahead
  static constexpr double kBermLead = 0.3;       ///< m, follow looks this far ahead of the blade
  static constexpr double kTopHalfHeight = 7.0;  ///< m, top view: half the frame's height
  /// s, filter time constants: the look-at point follows in about 0.25 s, the heading in about
  /// 0.6 s (slow enough that a pivot turn swings the view smoothly). Chosen by eye for a dozer
  /// turning at up to ~30 deg/s; not taken from a source.
  static constexpr double kPositionTau = 0.25;
  static constexpr double kHeadingTau = 0.6;

 private:
  CameraPreset preset_;
  double distance_, height_, fovDeg_;
  bool started_ = false;
  Eigen::Vector3d target_ = Eigen::Vector3d::Zero();
  double heading_ = 0.0;
};

}  // namespace soilbox
