#include "soil/detail/Avalanche.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "soil/detail/Constants.h"

namespace soil {

namespace {
// The 8 neighbours, axis links first.
constexpr int kDi[8] = {1, -1, 0, 0, 1, -1, 1, -1};
constexpr int kDj[8] = {0, 0, 1, -1, 1, 1, -1, -1};

// Sum of values in ascending order: the same bits whatever order they were produced in.
double sortedSum(std::vector<double>& v) {
  std::sort(v.begin(), v.end());
  double s = 0.0;
  for (double x : v) s += x;
  return s;
}
}  // namespace

Avalanche::Avalanche(const SoilSettings& s) : settings_(s) {}

void Avalanche::resize(const HeightGrid& grid) {
  const int tilesX = (grid.nx() + kTile - 1) / kTile, tilesY = (grid.ny() + kTile - 1) / kTile;
  if (nx_ == grid.nx() && tiles_.size() == static_cast<std::size_t>(tilesX) * tilesY) return;
  nx_ = grid.nx();
  tilesX_ = tilesX;
  tiles_.clear();
  tiles_.resize(static_cast<std::size_t>(tilesX) * tilesY);
  lastTileIndex_ = ~0u;
  lastTile_ = nullptr;
  active_.clear();
}

// i, j >= 0: shifts and masks instead of divisions.
inline Avalanche::Tile& Avalanche::tileAt(int i, int j) {
  const unsigned ti = static_cast<unsigned>(i) >> kTileShift;
  const unsigned tj = static_cast<unsigned>(j) >> kTileShift;
  const unsigned k = tj * static_cast<unsigned>(tilesX_) + ti;
  if (k == lastTileIndex_) return *lastTile_;  // neighbouring cells mostly share a tile
  std::unique_ptr<Tile>& t = tiles_[k];
  if (!t) t = std::make_unique<Tile>();
  lastTileIndex_ = k;
  lastTile_ = t.get();
  return *t;
}

inline std::uint8_t& Avalanche::marked(int i, int j) {
  return tileAt(i, j).marked[((static_cast<unsigned>(j) & kTileMask) << kTileShift) |
                             (static_cast<unsigned>(i) & kTileMask)];
}

inline int& Avalanche::inLinks(int i, int j) {
  return tileAt(i, j).inLinks[((static_cast<unsigned>(j) & kTileMask) << kTileShift) |
                              (static_cast<unsigned>(i) & kTileMask)];
}

void Avalanche::add(int i, int j) {
  std::uint8_t& m = marked(i, j);
  if (m) return;
  m = 1;
  active_.push_back(j * nx_ + i);
}

void Avalanche::activate(const HeightGrid& grid, const CellRect& cells) {
  resize(grid);
  if (cells.empty()) return;
  const int i0 = std::max(0, cells.iMin), i1 = std::min(grid.nx() - 1, cells.iMax);
  const int j0 = std::max(0, cells.jMin), j1 = std::min(grid.ny() - 1, cells.jMax);
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) add(i, j);
}

void Avalanche::save(StateWriter& out) const {
  out.tag("AVAL");
  out.put(active_);
}

void Avalanche::restore(StateReader& in, const HeightGrid& grid) {
  in.expectTag("AVAL");
  std::vector<int> active;
  in.get(active);
  nx_ = 0;  // a fresh set of marks
  resize(grid);
  const int cells = grid.nx() * grid.ny();
  for (int k : active) {
    if (k < 0 || k >= cells) throw std::runtime_error("the saved avalanche region lies outside the grid");
    add(k % grid.nx(), k / grid.nx());
  }
}

int Avalanche::relax(HeightGrid& grid, MassLedger& /*ledger: the border is closed*/) {
  resize(grid);
  CellRect touched = grid.takeTouched();
  if (!touched.empty()) {
    touched.iMin -= 1;
    touched.jMin -= 1;
    touched.iMax += 1;
    touched.jMax += 1;
    activate(grid, touched);
  }
  if (active_.empty()) return 0;
  std::sort(active_.begin(), active_.end());

  const int nx = grid.nx();
  const double dx = grid.dx();
  const double area = grid.cellArea();
  const double tanRepose = std::tan(degToRad(settings_.material.reposeAngleDeg));
  const double rhoLoose = settings_.material.looseDensity;
  const double f = settings_.avalancheFraction;

  // Pass 1: the links that move, from the current state; their masses need the link counts.
  struct Candidate {
    int from, to;
    int* toLinks;         // the receiver's inLinks slot
    double close, avail;  // kg
  };
  std::vector<Candidate> candidates;
  std::vector<int> outLinks(active_.size(), 0);
  for (std::size_t a = 0; a < active_.size(); ++a) {
    const int c = active_[a];
    const int i = c % nx, j = c / nx;
    marked(i, j) = 0;  // the next region is marked afresh below
    const double hc = grid.height(i, j);
    const double floorC = grid.bedrock(i, j);
    const double rhoC = grid.density(i, j);
    for (int d = 0; d < 8; ++d) {
      const int in = i + kDi[d], jn = j + kDj[d];
      if (!grid.inside(in, jn)) continue;
      const double len = d < 4 ? dx : dx * std::sqrt(2.0);
      const double hn = grid.height(in, jn);
      const double excess = hc - hn - tanRepose * len;
      const double avail = hc - std::max(hn, floorC);
      if (!(excess > kAvalancheSettleSlope * len) || !(avail > kAvalancheSettleSlope * len)) continue;
      const int n = grid.index(in, jn);
      int& toLinks = inLinks(in, jn);
      candidates.push_back(
          {c, n, &toLinks, excess * area / (1.0 / rhoC + 1.0 / rhoLoose), avail * rhoC * area});
      ++outLinks[a];
      ++toLinks;
    }
  }

  // Pass 2: link masses, and each donor's outgoing total (its links are contiguous).
  links_.clear();
  std::vector<double> scratch;
  std::vector<std::pair<int, double>> outTotals;
  std::size_t next = 0;
  for (std::size_t a = 0; a < active_.size(); ++a) {
    if (outLinks[a] == 0) continue;
    scratch.clear();
    for (int l = 0; l < outLinks[a]; ++l, ++next) {
      const Candidate& cd = candidates[next];
      const int shared = std::max(outLinks[a], *cd.toLinks);
      const double m = f * std::min(cd.close, cd.avail) / shared;
      links_.push_back({cd.from, cd.to, m});
      scratch.push_back(m);
    }
    outTotals.emplace_back(active_[a], sortedSum(scratch));
  }
  for (const Candidate& cd : candidates) *cd.toLinks = 0;

  // Each receiver's incoming total, summed in sorted order.
  std::sort(links_.begin(), links_.end(),
            [](const Link& x, const Link& y) { return x.to != y.to ? x.to < y.to : x.mass < y.mass; });
  std::vector<std::pair<int, double>> inTotals;
  for (std::size_t l = 0; l < links_.size();) {
    scratch.clear();
    const int to = links_[l].to;
    for (; l < links_.size() && links_[l].to == to; ++l) scratch.push_back(links_[l].mass);
    inTotals.emplace_back(to, sortedSum(scratch));
  }

  // Apply: every donor gives, then every receiver takes. The next active region is the
  // neighbourhood of the cells that changed.
  active_.clear();
  std::vector<int> changed;
  for (const auto& [c, kg] : outTotals) {
    grid.removeMass(c % nx, c / nx, kg);
    changed.push_back(c);
  }
  for (const auto& [c, kg] : inTotals) {
    grid.addMass(c % nx, c / nx, kg, rhoLoose);
    changed.push_back(c);
  }
  std::sort(changed.begin(), changed.end());
  changed.erase(std::unique(changed.begin(), changed.end()), changed.end());
  for (int c : changed) {
    const int i = c % nx, j = c / nx;
    add(i, j);
    for (int d = 0; d < 8; ++d)
      if (grid.inside(i + kDi[d], j + kDj[d])) add(i + kDi[d], j + kDj[d]);
  }
  grid.takeTouched();  // our own moves: tracked above, cell by cell
  return static_cast<int>(changed.size());
}

}  // namespace soil
