#pragma once
// The dozer as the frames show it: two tracks with shoes, sprocket, idler and rollers, a body
// with engine hood and cab, push arms and a curved moldboard with its cutting edge, all built
// from the vehicle's own boxes (Dozer::bodyBoxes(), i.e. the sizes of its DozerSettings) so a
// scene's machine is drawn to its own dimensions and pose.
//
// Design note. Every piece is a box or a cylinder placed in the frame of the body it belongs to,
// with its size a share of that body's half extents (or a fixed size in m for small details:
// shoe thickness, grouser height, exhaust radius), so the model moves exactly with the bodies
// Bullet steps and never needs its own state. The moldboard is a circular arc of slats in the
// blade's x-z plane, concave towards +x (forward), spanning the blade box's height; the cutting
// edge is the arc's lowest slat, in steel grey.
#include <vector>

#include "src/render/Renderer.h"
#include "vehicle/Dozer.h"

namespace soilbox {

/// Appends the pieces of the machine made of `parts` (chassis, tracks, blade, arms) to `out`.
void appendMachine(const std::vector<vehicle::BodyBox>& parts, std::vector<RenderBox>& out);

/// Colours of the machine (RGB in [0, 1]).
inline const Eigen::Vector3f kMachineYellow{0.93f, 0.68f, 0.08f};
inline const Eigen::Vector3f kMachineSteel{0.46f, 0.46f, 0.48f};
inline const Eigen::Vector3f kMachineRubber{0.13f, 0.13f, 0.14f};

}  // namespace soilbox
