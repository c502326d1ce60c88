#include "src/Outputs.h"

#include <cinttypes>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "src/InputError.h"
#include "src/Simulation.h"

namespace soilbox {

namespace {

const char* fidelityName(Fidelity f) { return f == Fidelity::Hybrid ? "hybrid" : "grid"; }

std::string hex(std::uint64_t v) {
  char buf[24];
  std::snprintf(buf, sizeof buf, "%016" PRIx64, v);
  return buf;
}

}  // namespace

MetricsWriter::MetricsWriter(const std::string& path) {
  file_ = std::fopen(path.c_str(), "w");
  if (!file_) throw InputError(path, 0, "cannot create the metrics file");
  std::fputs(
      "time_s,x_m,y_m,z_m,heading_rad,speed_mps,yaw_rate_radps,belt_left_mps,belt_right_mps,"
      "slip_left,slip_right,sinkage_left_m,sinkage_right_m,blade_edge_z_m,blade_edge_rel_m,"
      "blade_force_x_n,blade_force_y_n,blade_force_z_n,blade_force_h_n,cut_mass_kg,berm_mass_kg,"
      "cut_depth_m,avalanche_cells,grid_mass_kg,particle_mass_kg,left_domain_kg,mass_drift_rel,"
      "substeps",
      file_);
  for (const char* stage : kStageNames) std::fprintf(file_, ",t_%s_s", stage);
  std::fputc('\n', file_);
}

MetricsWriter::~MetricsWriter() {
  if (file_) std::fclose(file_);
}

void MetricsWriter::flush() { std::fflush(file_); }

void MetricsWriter::write(const Simulation& sim) {
  const StepReport& r = sim.lastStep();
  vehicle::DozerTelemetry d{};
  if (sim.dozer()) d = sim.dozer()->telemetry();
  const Eigen::Vector3d& f = r.excavation.load.force;
  const soil::MassLedger& l = sim.ledger();
  std::fprintf(file_,
               "%.6f,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,"
               "%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%d,%.17g,%.17g,%.17g,%.6e,%d",
               sim.time(), d.position.x(), d.position.y(), d.position.z(), d.heading, d.forwardSpeed,
               d.yawRate, d.tracks[0].beltSpeed, d.tracks[1].beltSpeed, d.tracks[0].slip,
               d.tracks[1].slip, d.tracks[0].meanSinkage, d.tracks[1].meanSinkage, d.bladeEdgeHeight,
               d.bladeEdgeRelative, f.x(), f.y(), f.z(), std::hypot(f.x(), f.y()),
               r.excavation.cutMass, r.excavation.bermMass, r.excavation.cutDepth, r.avalancheCells,
               r.gridMass, l.particleMass, l.leftDomain, r.massDrift, d.substeps);
  for (double t : sim.profile().last) std::fprintf(file_, ",%.3e", t);
  std::fputc('\n', file_);
}

nlohmann::json makeSummary(const Simulation& sim, double wallSeconds, const std::string& replay) {
  const SceneConfig& sc = sim.scene();
  const double initial = sim.ledger().initialMass;
  const double finalMass = sim.totalSoilMass();
  nlohmann::json timing = nlohmann::json::object();
  for (std::size_t s = 0; s < kStageNames.size(); ++s) timing[kStageNames[s]] = sim.profile().total[s];
  nlohmann::json j;
  j["scene"] = sc.sourcePath;
  j["replay"] = replay;
  j["fidelity"] = fidelityName(sc.sim.fidelity);
  j["steps"] = sim.steps();
  j["sim_time_s"] = sim.time();
  j["wall_time_s"] = wallSeconds;
  j["real_time_factor"] = wallSeconds > 0.0 ? sim.time() / wallSeconds : 0.0;
  j["final_terrain_volume_m3"] = sim.terrainVolume();
  j["initial_soil_mass_kg"] = initial;
  j["final_soil_mass_kg"] = finalMass;
  j["mass_drift_rel"] = initial > 0.0 ? (finalMass - initial) / initial : 0.0;
  j["grid_hash"] = hex(sim.grid().hash());
  j["state_hash"] = hex(sim.stateHash());
  j["blade"] = {{"work_j", sim.bladeWork()},
                {"mean_horizontal_force_n", sim.meanHorizontalBladeForce()}};
  j["particles"] = {{"peak_alive", 0}, {"spawned", 0}, {"merged", 0}};
  j["timing"] = timing;
  j["settings"] = {{"step_s", sc.sim.step},
                   {"max_vehicle_substep_s", sc.sim.maxVehicleSubstep},
                   {"cell_size_m", sc.terrain.cellSize},
                   {"grid_cells", static_cast<long long>(sim.grid().nx()) * sim.grid().ny()},
                   {"vehicle", sc.dozer.has_value()}};
  j["build"] = {{"version", SOILBOX_VERSION}, {"compiler", __VERSION__},
#ifdef NDEBUG
                {"optimised", true}
#else
                {"optimised", false}
#endif
  };
  if (sim.dozer()) {
    const vehicle::DozerTelemetry d = sim.dozer()->telemetry();
    j["dozer"] = {{"final_position_m", {d.position.x(), d.position.y(), d.position.z()}},
                  {"final_heading_rad", d.heading}};
  }
  return j;
}

void writeTextFile(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".part";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw InputError(path, 0, "cannot create the output file");
    f << text;
    if (!f) throw InputError(path, 0, "cannot write the output file");
  }
  std::filesystem::rename(tmp, path);
}

std::string esriAsciiGrid(const soil::HeightGrid& grid) {
  const soil::GridSpec& s = grid.spec();
  std::string out;
  out.reserve(static_cast<std::size_t>(s.nx) * s.ny * 12 + 200);
  char buf[64];
  std::snprintf(buf, sizeof buf, "ncols %d\nnrows %d\n", s.nx, s.ny);
  out += buf;
  std::snprintf(buf, sizeof buf, "xllcorner %.9g\nyllcorner %.9g\n", s.x0, s.y0);
  out += buf;
  std::snprintf(buf, sizeof buf, "cellsize %.9g\nNODATA_value -9999\n", s.dx);
  out += buf;
  for (int j = s.ny - 1; j >= 0; --j) {
    for (int i = 0; i < s.nx; ++i) {
      std::snprintf(buf, sizeof buf, i ? " %.6f" : "%.6f", grid.height(i, j));
      out += buf;
    }
    out += '\n';
  }
  return out;
}

}  // namespace soilbox
