#pragma once
// The avalanche: relaxes the grid where the slope between neighbouring cells is steeper than the
// angle of repose, by moving mass downhill.
//
// Design note. Each relax() is one explicit (Jacobi) step on the 8-neighbour stencil: the slope of
// a link is the height difference over the centre distance (dx, or dx sqrt 2 on diagonals). Every
// link from the current state whose slope exceeds tan(repose) by more than kAvalancheSettleSlope,
// and whose upper cell has soil above the lower cell's surface (never bedrock: a bedrock step may
// stay as steep as it is), carries the mass
//     m = f * min(m_close, m_avail) / max(nOut(upper), nIn(lower)),
// where m_close is the mass that would bring the pair exactly to the repose slope (the upper
// column drops m / (rho_upper dx^2), the lower rises m / (rho_loose dx^2)), m_avail the soil above
// the lower surface, and f = SoilSettings::avalancheFraction. For an isolated pair that relaxes
// the share f of the excess per step; dividing by the number of links leaving the donor and
// entering the receiver keeps a lone column or a lone pit from overshooting (with f <= 1/2 a cell
// gives or takes at most half of what its steepest link would close) and never takes more than
// half of a column's soil. All fluxes are computed before any is applied, and each cell's
// outgoing and incoming totals are summed in sorted order, so the result is the same, bit for
// bit, for a scene and its mirror image or transpose: it does not depend on sweep order.
// Mass leaves through HeightGrid::removeMass and arrives through addMass at the loose density.
// The grid's border is closed: soil piles against it, none leaves, so the ledger is unchanged.
//
// Active region. A still grid costs nothing: relax() examines only the cells changed since its
// last call (HeightGrid::takeTouched, grown by one cell) and the neighbourhood of the cells it
// moved itself in its last call; cells that stop moving drop out. It consumes the grid's touched
// record, also for its own moves, which it tracks itself. Its per-cell marks live in tiles
// allocated where it works, so neither its memory nor its first step grows with the site's size
// (docs/scaling.md).
#include <cstdint>
#include <memory>
#include <vector>

#include "soil/detail/HeightGrid.h"
#include "soil/detail/MassLedger.h"
#include "soil/detail/SoilSettings.h"
#include "soil/detail/StateArchive.h"

namespace soil {

/// -, a link whose slope exceeds tan(repose) by less than this is settled, and soil thinner than
/// this times the link length does not move. In angle that is 0.04 deg at 33 deg (d tan / d theta
/// = 1 / cos^2), far below the scatter of measured angles of repose (1-2 deg), while it bounds the
/// settling time of the geometric tail of the relaxation. A settled grid's steepest soil slope is
/// therefore at most tan(repose) + kAvalancheSettleSlope.
constexpr double kAvalancheSettleSlope = 1e-3;

class Avalanche {
 public:
  explicit Avalanche(const SoilSettings& s);

  /// One relaxation step; returns the number of cells whose mass changed (0 once settled).
  int relax(HeightGrid& grid, MassLedger& ledger);

  /// Adds `cells` (clamped to the grid) to the region the next relax() examines: for a surface
  /// that starts steeper than the repose angle (a heightmap, a loaded pile).
  void activate(const HeightGrid& grid, const CellRect& cells);

  /// Number of cells the next relax() will examine (0 for a settled, untouched grid).
  int activeCells() const { return static_cast<int>(active_.size()); }

  /// True when relax() would examine nothing: the grid is settled and untouched since the last
  /// call. A caller may then skip it (and its timing); the state is the same either way.
  bool idle(const HeightGrid& grid) const { return active_.empty() && grid.touched().empty(); }

  /// The active region, in the order the next relax() examines it; restore() needs the grid the
  /// avalanche works on.
  void save(StateWriter& out) const;
  void restore(StateReader& in, const HeightGrid& grid);

 private:
  struct Link {
    int from, to;  // cell indices, upper and lower
    double mass;   // kg
  };
  // Per-cell bookkeeping in tiles of kTile x kTile cells, allocated where the avalanche first
  // works: its memory follows the disturbed area, not the site, and no step pays for the site.
  static constexpr unsigned kTileShift = 6, kTileMask = (1u << kTileShift) - 1;
  static constexpr int kTile = 1 << kTileShift;
  struct Tile {
    std::uint8_t marked[kTile * kTile] = {};  // 1 while the cell is in active_
    int inLinks[kTile * kTile] = {};          // scratch: links entering each cell this step
  };
  void resize(const HeightGrid& grid);
  Tile& tileAt(int i, int j);
  std::uint8_t& marked(int i, int j);
  int& inLinks(int i, int j);
  void add(int i, int j);

  SoilSettings settings_;
  std::vector<int> active_;                   // cells to examine next, unique
  std::vector<std::unique_ptr<Tile>> tiles_;  // [tilesX * tilesY], null where never active
  int nx_ = 0, tilesX_ = 0;                   // the grid's nx, tiles along x
  unsigned lastTileIndex_ = ~0u;              // the tile tileAt() returned last, and where
  Tile* lastTile_ = nullptr;
  std::vector<Link> links_;  // scratch, grouped by donor
};

}  // namespace soil
