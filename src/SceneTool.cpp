// Kinematics of a scene's tools: a piecewise-linear path of position and pitch through keyframes.
#include <algorithm>
#include <cmath>

#include "soil/SoilWorld.h"
#include "src/Scene.h"

namespace soilbox {

SceneToolState sceneToolState(const SceneTool& tool, double t) {
  const std::vector<ToolKeyframe>& k = tool.keyframes;
  SceneToolState out;
  const Eigen::Vector3d yawAxis = Eigen::Vector3d::UnitZ();
  const Eigen::AngleAxisd yaw(soil::degToRad(tool.headingDeg), yawAxis);
  auto frameAt = [&](const Eigen::Vector3d& p, double pitchDeg) {
    Eigen::Isometry3d f = Eigen::Isometry3d::Identity();
    // Pitch about the tool's y axis, right-handed: a positive pitch turns +x (the face) downwards.
    f.linear() =
        (yaw * Eigen::AngleAxisd(soil::degToRad(pitchDeg), Eigen::Vector3d::UnitY())).toRotationMatrix();
    f.translation() = p;
    return f;
  };
  if (k.empty()) return out;
  if (t <= k.front().time || k.size() == 1) {
    out.frame = frameAt(k.front().position, k.front().pitchDeg);
    return out;
  }
  std::size_t s = 0;  // the segment [k[s], k[s + 1]) that t falls in
  for (; s + 1 < k.size(); ++s) {
    out.travel += s > 0 ? (k[s].position - k[s - 1].position).norm() : 0.0;
    if (t < k[s + 1].time) break;
  }
  if (s + 1 >= k.size()) {
    out.travel += (k.back().position - k[k.size() - 2].position).norm();
    out.frame = frameAt(k.back().position, k.back().pitchDeg);
    return out;
  }
  const ToolKeyframe& a = k[s];
  const ToolKeyframe& b = k[s + 1];
  const double span = b.time - a.time;
  const double u = (t - a.time) / span;
  const Eigen::Vector3d p = a.position + u * (b.position - a.position);
  out.frame = frameAt(p, a.pitchDeg + u * (b.pitchDeg - a.pitchDeg));
  out.velocity = (b.position - a.position) / span;
  out.angularVelocity = (yaw * Eigen::Vector3d::UnitY()) * (soil::degToRad(b.pitchDeg - a.pitchDeg) / span);
  out.travel += (p - a.position).norm();
  return out;
}

std::vector<soil::NamedTool> sceneToolShapes(const std::vector<SceneTool>& tools, double t) {
  std::vector<soil::NamedTool> out;
  for (const SceneTool& tool : tools) {
    const SceneToolState st = sceneToolState(tool, t);
    for (const SceneToolBox& box : tool.boxes) {
      soil::NamedTool named;
      named.name = tool.name;
      soil::ToolShape& shape = named.shape;
      Eigen::Isometry3d local = Eigen::Isometry3d::Identity();
      local.linear() =
          Eigen::AngleAxisd(soil::degToRad(box.pitchDeg), Eigen::Vector3d::UnitY()).toRotationMatrix();
      local.translation() = box.center;
      shape.pose = st.frame * local;
      shape.halfExtents = 0.5 * box.size;
      shape.angularVelocity = st.angularVelocity;
      shape.linearVelocity =
          st.velocity + st.angularVelocity.cross(shape.pose.translation() - st.frame.translation());
      shape.cuts = tool.cuts;
      out.push_back(named);
    }
  }
  return out;
}

}  // namespace soilbox
