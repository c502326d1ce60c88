#include "src/VtkSeries.h"

#include <algorithm>
#include <cstdio>
#include <cstring>

#include "src/Outputs.h"

namespace soilbox {
namespace {

// The arrays of one file, collected into its appended section; each DataArray's offset is the
// byte position of its block (UInt64 byte count, then the data) after the section's '_'.
class Appended {
 public:
  template <typename T>
  std::string array(const char* type, const char* name, int components, const std::vector<T>& data) {
    char head[200];
    std::snprintf(head, sizeof head,
                  "<DataArray type=\"%s\" Name=\"%s\" NumberOfComponents=\"%d\" format=\"appended\" "
                  "offset=\"%zu\"/>\n",
                  type, name, components, bytes_.size());
    const std::uint64_t n = data.size() * sizeof(T);
    const char* p = reinterpret_cast<const char*>(&n);
    bytes_.insert(bytes_.end(), p, p + sizeof n);
    const char* d = reinterpret_cast<const char*>(data.data());
    bytes_.insert(bytes_.end(), d, d + n);
    return head;
  }
  std::string section() const {
    return "<AppendedData encoding=\"raw\">\n_" + std::string(bytes_.begin(), bytes_.end()) +
           "\n</AppendedData>\n";
  }

 private:
  std::vector<char> bytes_;
};

const char* kHeader =
    "<?xml version=\"1.0\"?>\n<VTKFile type=\"%s\" version=\"1.0\" byte_order=\"LittleEndian\" "
    "header_type=\"UInt64\">\n";

std::string header(const char* type) {
  char buf[200];
  std::snprintf(buf, sizeof buf, kHeader, type);
  return buf;
}

std::string timeField(double time) {
  char buf[200];
  std::snprintf(buf, sizeof buf,
                "<FieldData><DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" "
                "format=\"ascii\">%.17g</DataArray></FieldData>\n",
                time);
  return buf;
}

}  // namespace

void PvdIndex::add(double time, const std::string& file) {
  entries_.emplace_back(time, file);
  std::string out =
      "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n"
      "<Collection>\n";
  char buf[600];
  for (const auto& [t, f] : entries_) {
    std::snprintf(buf, sizeof buf, "<DataSet timestep=\"%.17g\" part=\"0\" file=\"%s\"/>\n", t, f.c_str());
    out += buf;
  }
  out += "</Collection>\n</VTKFile>\n";
  writeTextFile(path_, out);
}

std::string particlesVtp(const soil::DemState& p, double time, std::int64_t newAbove, double settleSpeed) {
  const std::size_t n = p.position.size();
  Appended a;
  std::vector<double> points(3 * n), velocity(3 * n), speed(n);
  std::vector<std::int64_t> connectivity(n), offsets(n);
  std::vector<std::uint8_t> state(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      points[3 * i + k] = p.position[i][k];
      velocity[3 * i + k] = p.velocity[i][k];
    }
    speed[i] = p.velocity[i].norm();
    connectivity[i] = static_cast<std::int64_t>(i);
    offsets[i] = static_cast<std::int64_t>(i + 1);
    const ParticleState s = static_cast<std::int64_t>(p.id[i]) > newAbove ? ParticleState::New
                            : speed[i] >= settleSpeed                     ? ParticleState::Moving
                                                                          : ParticleState::Settling;
    state[i] = static_cast<std::uint8_t>(s);
  }
  char piece[160];
  std::snprintf(
      piece, sizeof piece,
      "<Piece NumberOfPoints=\"%zu\" NumberOfVerts=\"%zu\" NumberOfLines=\"0\" NumberOfStrips=\"0\" "
      "NumberOfPolys=\"0\">\n",
      n, n);
  std::string out = header("PolyData") + "<PolyData>\n" + timeField(time) + piece;
  out += "<PointData Scalars=\"radius\" Vectors=\"velocity\">\n";
  out += a.array("UInt32", "id", 1, p.id);
  out += a.array("Float64", "radius", 1, p.radius);
  out += a.array("Float64", "velocity", 3, velocity);
  out += a.array("Float64", "speed", 1, speed);
  out += a.array("UInt8", "state", 1, state);
  out += "</PointData>\n<Points>\n" + a.array("Float64", "Points", 3, points) + "</Points>\n<Verts>\n";
  out += a.array("Int64", "connectivity", 1, connectivity);
  out += a.array("Int64", "offsets", 1, offsets);
  out += "</Verts>\n</Piece>\n</PolyData>\n" + a.section() + "</VTKFile>\n";
  return out;
}

std::string terrainVti(const soil::HeightGrid& grid, const std::vector<double>& initial, double time) {
  const soil::GridSpec& s = grid.spec();
  const std::size_t n = static_cast<std::size_t>(s.nx) * s.ny;
  // Float32: a micrometre at 10 m, half the size of doubles (a series is one file a frame).
  std::vector<float> height(n), dz(n);
  std::vector<std::uint8_t> disturbed(n);
  for (int j = 0, k = 0; j < s.ny; ++j)
    for (int i = 0; i < s.nx; ++i, ++k) {
      height[k] = static_cast<float>(grid.height(i, j));
      dz[k] = initial.size() == n ? static_cast<float>(grid.height(i, j) - initial[k]) : 0.0f;
      disturbed[k] = grid.disturbed(i, j) ? 1 : 0;
    }
  Appended a;
  char image[400];
  std::snprintf(
      image, sizeof image,
      "<ImageData WholeExtent=\"0 %d 0 %d 0 0\" Origin=\"%.17g %.17g 0\" Spacing=\"%.17g %.17g 1\">\n",
      s.nx - 1, s.ny - 1, s.x0 + 0.5 * s.dx, s.y0 + 0.5 * s.dx, s.dx, s.dx);
  char piece[100];
  std::snprintf(piece, sizeof piece, "<Piece Extent=\"0 %d 0 %d 0 0\">\n", s.nx - 1, s.ny - 1);
  std::string out = header("ImageData") + image + timeField(time) + piece;
  out += "<PointData Scalars=\"height\">\n";
  out += a.array("Float32", "height", 1, height);
  out += a.array("Float32", "dz", 1, dz);
  out += a.array("UInt8", "disturbed", 1, disturbed);
  out += "</PointData>\n</Piece>\n</ImageData>\n" + a.section() + "</VTKFile>\n";
  return out;
}

}  // namespace soilbox
