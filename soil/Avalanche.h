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
// record, also for its own moves, which it tracks itself.
#include <cstdint>
#include <vector>

#include "soil/HeightGrid.h"
#include "soil/MassLedger.h"
#include "soil/SoilSettings.h"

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

 private:
  struct Link {
    int from, to;  // cell indices, upper and lower
    double mass;   // kg
  };
  void resize(const HeightGrid& grid);
  void add(int k);

  SoilSettings settings_;
  std::vector<int> active_;           // cells to examine next, unique
  std::vector<std::uint8_t> marked_;  // [nx*ny] 1 while the cell is in active_
  std::vector<int> inLinks_;          // [nx*ny] scratch: links entering each cell this step
  std::vector<Link> links_;           // scratch, grouped by donor
};

}  // namespace soil
