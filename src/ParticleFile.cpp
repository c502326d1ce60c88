#include "src/ParticleFile.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>

#include "src/InputError.h"

namespace soilbox {

namespace {

std::string trimmed(const std::string& s) {
  const auto first = std::find_if_not(s.begin(), s.end(), [](unsigned char c) { return std::isspace(c); });
  const auto last =
      std::find_if_not(s.rbegin(), s.rend(), [](unsigned char c) { return std::isspace(c); }).base();
  return first < last ? std::string(first, last) : std::string();
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

void checkSphere(const std::string& path, int line, const Eigen::Vector3d& c, double r) {
  if (!c.allFinite() || !std::isfinite(r) || !(r > 0.0))
    throw InputError(path, line, "expected a finite centre and a radius > 0 (m)");
}

SphereBed readCsv(std::istream& in, const std::string& path) {
  SphereBed bed;
  std::string line;
  int n = 0;
  bool header = false;
  while (std::getline(in, line)) {
    ++n;
    const std::string t = trimmed(line);
    if (t.empty() || t[0] == '#') continue;
    if (!header) {
      std::string compact;
      for (char c : lower(t))
        if (!std::isspace(static_cast<unsigned char>(c))) compact += c;
      if (compact != "x,y,z,r") throw InputError(path, n, "expected the header line x,y,z,r");
      header = true;
      continue;
    }
    std::stringstream row(t);
    double v[4];
    for (int k = 0; k < 4; ++k) {
      std::string field;
      if (!std::getline(row, field, ',')) throw InputError(path, n, "expected four numbers x,y,z,r (m)");
      const std::string f = trimmed(field);
      char* end = nullptr;
      v[k] = std::strtod(f.c_str(), &end);
      if (f.empty() || *end != '\0')
        throw InputError(path, n, "expected four numbers x,y,z,r (m), got '" + f + "'");
    }
    std::string rest;
    if (std::getline(row, rest) && !trimmed(rest).empty())
      throw InputError(path, n, "expected four numbers x,y,z,r (m), got more");
    const Eigen::Vector3d c(v[0], v[1], v[2]);
    checkSphere(path, n, c, v[3]);
    bed.centres.push_back(c);
    bed.radii.push_back(v[3]);
  }
  if (!header) throw InputError(path, n, "expected the header line x,y,z,r");
  return bed;
}

// Reads whitespace-separated numbers, counting lines for messages.
class Tokens {
 public:
  Tokens(std::istream& in, const std::string& path) : in_(in), path_(path) {}
  bool word(std::string& w) {
    while (!(line_ >> w)) {
      std::string text;
      if (!std::getline(in_, text)) return false;
      ++n_;
      line_.clear();
      line_.str(text);
    }
    return true;
  }
  double number(const char* what) {
    std::string w;
    if (!word(w)) throw InputError(path_, n_, std::string("the file ends before ") + what);
    char* end = nullptr;
    const double v = std::strtod(w.c_str(), &end);
    if (*end != '\0') throw InputError(path_, n_, std::string("expected ") + what + ", got '" + w + "'");
    return v;
  }
  int line() const { return n_; }

 private:
  std::istream& in_;
  std::string path_;
  std::istringstream line_;
  int n_ = 0;
};

SphereBed readVtk(std::istream& in, const std::string& path) {
  Tokens tok(in, path);
  SphereBed bed;
  std::string w;
  std::size_t points = 0;
  bool sawPoints = false, sawRadius = false;
  while (tok.word(w)) {
    if (w == "POINTS") {
      points = static_cast<std::size_t>(tok.number("the number of points"));
      tok.word(w);  // the value type
      for (std::size_t k = 0; k < points; ++k) {
        const double x = tok.number("a point's x"), y = tok.number("a point's y"),
                     z = tok.number("a point's z");
        bed.centres.emplace_back(x, y, z);
      }
      sawPoints = true;
    } else if (w == "SCALARS") {
      std::string name, type;
      tok.word(name);
      tok.word(type);
      if (name != "radius") continue;
      if (!tok.word(w) || w != "1" || !tok.word(w) || w != "LOOKUP_TABLE" || !tok.word(w))
        throw InputError(path, tok.line(), "expected 'SCALARS radius double 1' and a LOOKUP_TABLE line");
      for (std::size_t k = 0; k < points; ++k) {
        const double r = tok.number("a radius");
        checkSphere(path, tok.line(), bed.centres[k], r);
        bed.radii.push_back(r);
      }
      sawRadius = true;
    }
  }
  if (!sawPoints || !sawRadius)
    throw InputError(path, tok.line(),
                     "expected a legacy VTK file with POINTS and the scalars 'radius' (as soilbox run "
                     "--particles-out writes)");
  return bed;
}

}  // namespace

SphereBed readSphereBed(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "cannot open the particle file");
  const std::string ext = lower(path.size() >= 4 ? path.substr(path.size() - 4) : path);
  if (ext == ".csv") return readCsv(in, path);
  if (ext == ".vtk") return readVtk(in, path);
  throw InputError(path, 0, "expected a .csv (x,y,z,r) or a legacy .vtk particle file");
}

}  // namespace soilbox
