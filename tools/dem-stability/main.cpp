// Prints the long DEM stability matrix (see StabilityMatrix.h): one line per cell with pass/fail,
// the worst overlap over diameter and the largest relative energy excursion. Exit code 1 when a
// cell fails. Usage: dem-stability [--quick] [--damping D] (SPOOK d for every cell, default 2)
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "tools/dem-stability/StabilityMatrix.h"

int main(int argc, char** argv) {
  using namespace soilbox::demstability;
  bool quick = false;
  double damping = Cell{}.damping;
  for (int a = 1; a < argc; ++a) {
    if (std::strcmp(argv[a], "--quick") == 0) {
      quick = true;
    } else if (std::strcmp(argv[a], "--damping") == 0 && a + 1 < argc) {
      damping = std::atof(argv[++a]);
    } else {
      std::fprintf(stderr, "usage: dem-stability [--quick] [--damping D]\n");
      return 2;
    }
  }
  std::vector<Cell> cells;
  for (double h : {1e-4, 1e-3, 1.0 / 60.0, 0.05})
    for (double young : {1e5, 7e7, 1e10})
      for (int it : {1, 10, 200}) {
        Cell c;
        c.h = h;
        c.young = young;
        c.iterations = it;
        c.duration = h < 5e-4 ? 0.3 : (quick ? 0.5 : 1.5);
        cells.push_back(c);
      }
  for (double h : {1e-3, 1.0 / 60.0, 0.05})
    for (double mu : {0.0, 0.91, 2.0})
      for (double muR : {0.0, 0.3}) {
        Cell c;
        c.h = h;
        c.mu = mu;
        c.muR = muR;
        cells.push_back(c);
      }
  for (double h : {1e-3, 1.0 / 60.0, 0.05}) {
    for (double ratio : {1e2, 1e3, 1e5}) {
      Cell c;
      c.h = h;
      c.massRatio = ratio;
      cells.push_back(c);
    }
    for (double v : {5.0, 20.0}) {
      Cell c;
      c.h = h;
      c.impactSpeed = v;
      cells.push_back(c);
    }
  }
  for (Cell& c : cells) c.damping = damping;
  int failed = 0;
  std::printf("%-78s %-5s %10s %12s  %s\n", "cell", "pass", "overlap/d", "dE/|E0|", "failing");
  for (const Cell& c : cells) {
    const CellResult r = runCell(c);
    std::string why;
    if (!r.finite) why += " non-finite";
    if (!r.noEnergyGain) why += " energy";
    if (!r.contained) why += " escaped";
    if (!r.massExact) why += " mass";
    if (!r.pass()) ++failed;
    std::printf("%-78s %-5s %10.4f %12.3e %s\n", describe(c).c_str(), r.pass() ? "PASS" : "FAIL",
                r.worstOverlap, r.energyGain, why.c_str());
    std::fflush(stdout);
  }
  std::printf("%d of %zu cells failed\n", failed, cells.size());
  return failed ? 1 : 0;
}
