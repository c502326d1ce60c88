#pragma once
// Initial blocks of particles for particle scenes: centres of equal spheres filling a
// box or a vertical cylinder, on a lattice (simple cubic or hexagonal close packed) with a jitter,
// or as a random loose packing. The functions only return centres; the caller adds them to a
// DemWorld with a mass from a density (DemWorld::addParticleOfDensity).
//
// Design note. Every sphere lies wholly inside the region and no two overlap, by construction:
// a lattice of spacing 2 r (1 + jitter) whose sites are moved by at most jitter * r keeps every
// pair at least 2 r apart. The random numbers come from splitmix64 (Steele, Lea and Flood 2014,
// "Fast splittable pseudorandom number generators"), turned into doubles by hand: std::
// distributions are not specified bit for bit and differ between standard libraries, and a scene
// must give the same particles everywhere. The random packing is random sequential addition
// (uniform candidates, kept when they overlap nothing), which saturates near a solid fraction of
// 0.38 in 3-D (Torquato, Uche and Stillinger 2006, Phys. Rev. E 74, 061308) and less next to walls;
// it is a loose start that gravity then compacts.
//
// Frame and units: world frame, z up (the cylinder's axis is vertical); SI units.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace soil {

/// splitmix64: a tiny, fully specified generator, so that seeded scenes match on every platform.
class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1), the top 53 bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

 private:
  std::uint64_t state_;
};

/// Where a block of particles goes: an axis-aligned box, or a vertical cylinder standing on its
/// base centre.
struct BlockRegion {
  enum class Shape { Box, Cylinder };
  Shape shape = Shape::Box;
  Eigen::Vector3d lower = Eigen::Vector3d::Zero();  ///< m, box: lowest corner
  Eigen::Vector3d upper = Eigen::Vector3d::Ones();  ///< m, box: highest corner
  Eigen::Vector3d base = Eigen::Vector3d::Zero();   ///< m, cylinder: centre of the bottom face
  double radius = 0.5;                              ///< m, cylinder
  double height = 1.0;                              ///< m, cylinder

  static BlockRegion box(const Eigen::Vector3d& lower, const Eigen::Vector3d& upper);
  static BlockRegion cylinder(const Eigen::Vector3d& base, double radius, double height);

  double volume() const;  ///< m^3
  /// True when the whole sphere (centre c, radius r) lies inside (touching the boundary counts).
  bool containsSphere(const Eigen::Vector3d& c, double r) const;
  Eigen::Vector3d boundsLower() const;  ///< m, of the axis-aligned bounding box
  Eigen::Vector3d boundsUpper() const;  ///< m
};

enum class Lattice { SimpleCubic, HexagonalClosePacked };

/// Sites of the lattice with nearest-neighbour spacing s = 2 r (1 + jitter), anchored so that the
/// first site's sphere of radius s / 2 touches the region's lowest corner of its bounding box
/// (x, y and z), kept where that sphere lies inside the region; then each centre is moved by a
/// uniform random offset in the ball of radius jitter * r. HCP: triangular layers in x-y (rows
/// along x, rows s sqrt(3)/2 apart in y, odd rows shifted s/2), layers s sqrt(2/3) apart in z,
/// odd layers shifted by (s/2, s sqrt(3)/6): the ABAB stacking. Order: layer by layer from the
/// bottom, rows by y, sites by x. Throws std::invalid_argument unless r > 0 and 0 <= jitter < 1.
std::vector<Eigen::Vector3d> latticeBlock(const BlockRegion& region, double r, Lattice lattice, double jitter,
                                          std::uint64_t seed);

/// A random loose packing by random sequential addition: uniform candidate centres in the
/// region, each kept if its sphere lies inside and overlaps none kept before, until maxCount
/// spheres are placed or kMaxMisses candidates in a row fail. Throws std::invalid_argument unless
/// r > 0.
std::vector<Eigen::Vector3d> randomLoosePacking(const BlockRegion& region, double r, std::uint64_t seed,
                                                std::size_t maxCount = static_cast<std::size_t>(-1));

/// Consecutive failed candidates after which randomLoosePacking stops (near saturation).
constexpr int kMaxMisses = 20000;

}  // namespace soil
