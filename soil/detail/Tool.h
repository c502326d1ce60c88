#pragma once
// A soil-working tool (the blade, or any body flagged as a tool) as the soil module sees it: an
// oriented box in world space with its rigid-body velocity. Tools are kinematic for the soil.
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

namespace soil {

struct ToolShape {
  /// World pose of the box centre. Local axes: +x the direction the tool pushes (out of its
  /// working face), +y along the cutting edge, +z up the face. The cutting edge is the local
  /// edge at (x = +halfExtents.x, z = -halfExtents.z).
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Eigen::Vector3d halfExtents = Eigen::Vector3d(0.15, 1.65, 0.65);  ///< m
  Eigen::Vector3d linearVelocity = Eigen::Vector3d::Zero();         ///< m/s, of the box centre
  Eigen::Vector3d angularVelocity = Eigen::Vector3d::Zero();        ///< rad/s
  /// Whether the tool cuts the grid (the blade). A body that only touches particles (the chassis,
  /// the tracks, which press the grid through the terramechanics instead) has false: the DEM and
  /// the merge rules see it, the excavation does not.
  bool cuts = true;

  /// Velocity (m/s) of the tool's material point at world position p.
  Eigen::Vector3d velocityAt(const Eigen::Vector3d& p) const {
    return linearVelocity + angularVelocity.cross(p - pose.translation());
  }
};

/// Force and torque (about the tool box centre) that the soil exerts on a tool, world frame.
struct ToolLoad {
  Eigen::Vector3d force = Eigen::Vector3d::Zero();   ///< N
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();  ///< N m
};

/// A scene's own tool, known by its name.
struct NamedTool {
  std::string name;
  ToolShape shape;
};

/// The tools of one step by role. The soil module works them in this order: the blade, the hull
/// boxes, the scene's tools.
struct ToolSet {
  std::optional<ToolShape> blade;  ///< the dozer's blade (cuts), if there is a dozer
  std::vector<ToolShape> hull;     ///< the dozer's chassis, left and right track (touch particles only)
  std::vector<NamedTool> scene;    ///< a scene's tools, in the scene's order

  bool empty() const { return !blade && hull.empty() && scene.empty(); }
};

/// The soil's load on each tool of a ToolSet, by the same roles and in the same order.
struct ToolLoads {
  ToolLoad blade;
  std::vector<ToolLoad> hull;
  std::vector<ToolLoad> scene;
};

}  // namespace soil
