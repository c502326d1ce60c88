// Drawbar pull against slip of one default track on Wong's dry sand: the soil model
// (soil::TrackSoilContact driven at a held slip, held at Bekker's static sinkage of its load, over
// fresh ground) beside Wong's method for the same track and soil (Janosi-Hanamoto thrust
// integrated over the contact, less Bekker's compaction resistance at that sinkage). Writes CSV to
// stdout: slip, the model's thrust, compaction resistance and drawbar pull, Wong's thrust,
// compaction resistance and drawbar pull, for one track and for the machine (two tracks), in kN.
// Usage: drawbar > docs/drawbar.csv. The machine's own dynamics (Bullet, driveline, pitch) are not
// in it; see docs/physics.md for what a whole dozer under a drawbar load does.
#include <cmath>
#include <cstdio>
#include <vector>

#include "soil/detail/Terramechanics.h"

int main() {
  const soil::BekkerParams bekker;
  const soil::SoilMaterial material;
  const double length = 2.7, width = 0.56, mass = 10000.0, g = 9.81;  // the default dozer's track
  const double load = mass * g, beltSpeed = 2.0, h = 1.0 / 240.0, dx = 0.1;
  const double sinkage = soil::bekkerSinkage(bekker, width, load / (length * width));
  const double k = bekker.kc / width + bekker.kphi, n1 = bekker.n + 1.0;
  const double wongResistance = width * k * std::pow(sinkage, n1) / n1;
  std::printf(
      "slip,model_thrust_kN,model_compaction_kN,model_drawbar_kN,wong_thrust_kN,wong_compaction_kN,"
      "wong_drawbar_kN,machine_model_drawbar_kN,machine_wong_drawbar_kN\n");
  for (double slip : {0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95}) {
    soil::GridSpec spec;
    spec.dx = dx;
    spec.nx = 180;
    spec.ny = 30;
    const std::size_t cells = static_cast<std::size_t>(spec.nx) * spec.ny;
    soil::HeightGrid grid(spec, std::vector<double>(cells, 0.0), std::vector<double>(cells, -2.0), 1800.0);
    soil::MassLedger ledger;
    soil::TrackSoilContact contact(bekker, material, length, width, dx, mass);
    soil::TrackState track;
    track.beltSpeed = beltSpeed;
    const double groundSpeed = (1.0 - slip) * beltSpeed;
    track.linearVelocity = Eigen::Vector3d(groundSpeed, 0.0, 0.0);
    const int steps = static_cast<int>(std::lround(4.0 / h)),
              averaged = static_cast<int>(std::lround(0.5 / h));
    double thrust = 0.0, resistance = 0.0, normal = 0.0;
    for (int s = 0; s < steps; ++s) {
      track.pose.translation() = Eigen::Vector3d(1.6 + groundSpeed * s * h, 1.5, -sinkage);
      const soil::TrackContactResult r = contact.step(track, h, grid, ledger);
      if (s >= steps - averaged) {
        thrust += r.shearForce / averaged;
        resistance += r.motionResistance / averaged;
        normal += r.normalLoad / averaged;
      }
    }
    const double wong = soil::wongThrust(bekker, length, width, normal, slip);
    std::printf("%.2f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f\n", slip, thrust / 1e3, resistance / 1e3,
                (thrust - resistance) / 1e3, wong / 1e3, wongResistance / 1e3, (wong - wongResistance) / 1e3,
                2.0 * (thrust - resistance) / 1e3, 2.0 * (wong - wongResistance) / 1e3);
  }
  return 0;
}
